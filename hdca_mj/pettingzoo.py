"""The public path of the PettingZoo adapter, `import hdca_mj.pettingzoo`
(`pip install "hdca-mujoco[pettingzoo]"`); the code lives in `hdca_mj.adapters.pettingzoo`.

```python
import hdca_mj.pettingzoo

env = hdca_mj.pettingzoo.parallel_env(n_robots=2, start="I12", start_yaw=0.0)
hdca = hdca_mj.pettingzoo.HDCAPolicies(env, {"courier0": "AR"})   # courier1: yours
obs, infos = env.reset(seed=0)
while env.agents:
    actions = hdca(obs)
    if "courier1" in env.agents:
        actions["courier1"] = env.action_space("courier1").sample()
    obs, rewards, terminations, truncations, infos = env.step(actions)
hdca(obs)                        # the last observations: the agents' records
print(hdca.records()["courier0"]["completion_time_s"])
```
"""
from hdca_mj.adapters.pettingzoo import (RENDER_MODES, SHARED_KEYS,  # noqa: F401
                                         CourierErrandsParallelEnv, HDCAPolicies,
                                         agent_name, parallel_env)
from hdca_mj.adapters.gym import ERRAND_BONUS, TIME_COST_PER_S  # noqa: F401

__all__ = ["CourierErrandsParallelEnv", "ERRAND_BONUS", "HDCAPolicies", "RENDER_MODES",
           "SHARED_KEYS", "TIME_COST_PER_S", "agent_name", "parallel_env"]
