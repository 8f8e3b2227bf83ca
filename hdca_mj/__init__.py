"""hdca-mujoco: hybrid dynamical cognitive agents (Aaron & Admoni 2010) on MuJoCo.

Layout:
  hdca_mj.suite      the office world as a dm-control suite (knows MuJoCo, knows no BDI)
  hdca_mj.agent      the HDCA agent (NumPy and numba kernels, knows no MuJoCo)
  hdca_mj.rollout    couples the two
  hdca_mj.policy     HDCA agents as a dm_env policy (TimeStep -> action) for your own loop
  hdca_mj.gym        the suite as a Gymnasium environment (the `gym` extra)
  hdca_mj.pettingzoo the suite as a PettingZoo ParallelEnv, an agent per courier (the
                     `pettingzoo` extra)

```python
import hdca_mj
env = hdca_mj.suite.load("courier", "errands", task_kwargs={"start": "I12", "start_yaw": 0.0})
policy = hdca_mj.policy(None, "AR", env)
```
"""
import importlib
import os
import sys

# MuJoCo reads MUJOCO_GL once, at import: before anything imports mujoco, machines without a
# display (Linux, no DISPLAY or WAYLAND_DISPLAY) default to headless EGL; with a display
# MuJoCo's own default (GLFW, which the interactive viewer needs) stays. A user's MUJOCO_GL
# always wins.
if ("MUJOCO_GL" not in os.environ and sys.platform.startswith("linux")
        and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))):
    os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"

__all__ = ["HDCAPolicy", "agent", "gym", "load_domain", "load_runs", "pettingzoo", "policy",
           "rollout", "suite", "__version__"]

# Loaded on first use (`import hdca_mj` stays cheap and sets MUJOCO_GL first).
_LAZY = {"policy": ("hdca_mj.adapters.policy", "policy"),
         "HDCAPolicy": ("hdca_mj.adapters.policy", "HDCAPolicy"),
         "load_domain": ("hdca_mj.agent.domain", "load_domain"),
         "agent": ("hdca_mj.agent", None),
         "gym": ("hdca_mj.adapters.gym", None),
         "pettingzoo": ("hdca_mj.pettingzoo", None),
         "rollout": ("hdca_mj.rollout", None),
         "suite": ("hdca_mj.suite", None),
         "load_runs": ("hdca_mj.outputs.tables", "load_runs")}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'hdca_mj' has no attribute {name!r}")
    module, attr = _LAZY[name]
    value = importlib.import_module(module)
    return value if attr is None else getattr(value, attr)


def __dir__():
    return sorted(set(globals()) | set(__all__))
