"""The office suite as Gymnasium environments, through Shimmy (`pip install "hdca-mujoco[gym]"`).

```python
import hdca_mj.gym
env = hdca_mj.gym.make("office-errands", start="I12", render_mode="rgb_array")
obs, info = env.reset(seed=0)       # the seed draws the start heading (and a random start)
frame = env.render()                # the top camera, 480 x 640 x 3
```

Observations are Gymnasium `Dict` spaces of the suite's arrays (see
`hdca_mj.suite.courier.Errands`), actions a `Box` of the suite's bounds (wheel speeds, or
[-1, 1] with `normalized_actions=True`). `render_mode="rgb_array"` renders the `top` camera
unless `render_kwargs` names another. The ids are also registered with Gymnasium
(`gymnasium.make("hdca_mj/office-errands-v0", ...)`).
"""
from __future__ import annotations

from typing import Any

import hdca_mj  # noqa: F401  (MUJOCO_GL before mujoco is imported)
from hdca_mj import suite

# Gymnasium id -> (domain, task) of hdca_mj.suite.
ENV_IDS = {"office-errands": ("courier", "errands")}
_RENDER_DEFAULTS = {"camera_id": "top", "height": 480, "width": 640}


def _shimmy():
    try:
        import shimmy
    except ImportError:
        raise ImportError('hdca_mj.adapters.gym needs the gym extra: pip install "hdca-mujoco[gym]"') \
            from None
    return shimmy


def make(env_id: str = "office-errands", render_mode: str | None = None,
         render_kwargs: dict[str, Any] | None = None, environment_kwargs=None,
         **task_kwargs):
    """A Gymnasium environment of the suite: `shimmy.DmControlCompatibilityV0` around
    `hdca_mj.suite.load(domain, task, task_kwargs, environment_kwargs)`.

    Args:
      env_id: one of `ENV_IDS` ("office-errands").
      render_mode: None, "rgb_array", "depth_array", "human" or "multi_camera" (Shimmy's).
      render_kwargs: for `physics.render` (default: camera "top", 480 x 640).
      environment_kwargs: for dm-control's `control.Environment`.
      **task_kwargs: the task's keyword arguments (start, n_robots, start_yaw, ...).

    Raises:
      ValueError: an unknown id (the message names the valid ones) or a bad task kwarg.
      ImportError: without the gym extra.
    """
    if env_id not in ENV_IDS:
        raise ValueError(f"env_id {env_id!r}: valid choices are {', '.join(ENV_IDS)}")
    shimmy = _shimmy()
    domain, task = ENV_IDS[env_id]
    env = suite.load(domain, task, task_kwargs=task_kwargs,
                     environment_kwargs=environment_kwargs)
    kwargs = None
    if render_mode in ("rgb_array", "depth_array"):
        kwargs = dict(_RENDER_DEFAULTS, **(render_kwargs or {}))
    elif render_kwargs:
        kwargs = dict(render_kwargs)
    return shimmy.DmControlCompatibilityV0(env, render_mode=render_mode, render_kwargs=kwargs)


def register() -> None:
    """Registers every id as "hdca_mj/ID-v0" with Gymnasium (done on import when available)."""
    import gymnasium
    for env_id in ENV_IDS:
        name = f"hdca_mj/{env_id}-v0"
        if name not in gymnasium.registry:
            gymnasium.register(name, entry_point=make, kwargs={"env_id": env_id})


try:
    register()
except ImportError:       # no gym extra: make() says how to install it
    pass
