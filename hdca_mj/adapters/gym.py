"""The courier suite as Gymnasium environments, through Shimmy (`pip install "hdca-mujoco[gym]"`).

```python
import gymnasium
env = gymnasium.make("hdca_mj.gym:hdca_mj/courier-errands-v0", start="I12",
                     render_mode="rgb_array")   # "module:id" imports hdca_mj.gym itself
obs, info = env.reset(seed=0)       # the seed draws the start heading (and a random start)
frame = env.render()                # the top camera, 480 x 640 x 3
```

Ids: "hdca_mj/courier-errands-v0" (any world: `world=` a shipped world's name or a manifest
path; default the office) and "hdca_mj/office-errands-v0" (the same environment, its older
name). `hdca_mj.gym.make("courier-errands", ...)` makes the same environment without
Gymnasium's registry wrappers.

The environment (`CourierErrandsEnv`, a `shimmy.DmControlCompatibilityV0`):

* observations: a `Dict` of float32 `Box`es of the suite's arrays (see
  `hdca_mj.suite.task.Errands`), bounded where the values are (`observation_space`);
* actions: the suite's float64 `Box` (wheel speeds in rad/s and a service request, or [-1, 1]
  with `normalized_actions=True`);
* reward: `ERRAND_BONUS` per errand done, minus `TIME_COST_PER_S` per simulated second while
  errands remain (mean over couriers): the return is highest for doing every errand soonest;
* terminated when every courier has done all its errands, truncated at the time limit
  (`time_limit`, 150 s);
* `metadata["render_fps"]`: the control rate (10 for the 0.1 s control step).

`HDCAGymPolicy(env, "AR")` drives the couriers with HDCA agents, an observation -> action
callable for a Gymnasium loop.
"""
from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

import hdca_mj  # noqa: F401  (MUJOCO_GL before mujoco is imported)
from hdca_mj import suite
from hdca_mj.suite import sensing

# Gymnasium id -> (domain, task) of hdca_mj.suite. "office-errands" is the older name of
# "courier-errands" (the office is the default world of both).
ENV_IDS = {"courier-errands": ("courier", "errands"), "office-errands": ("courier", "errands")}
_RENDER_DEFAULTS = {"camera_id": "top", "height": 480, "width": 640}

# The Gymnasium reward (the dm_env task's own reward, the fraction of errands done, is in
# `info["errands_fraction"]`). Per courier and control step:
#     ERRAND_BONUS * (errands newly done) - TIME_COST_PER_S * control_timestep * (errands left
#     at the start of the step),
# then the mean over couriers. Every courier that finishes collects the same bonus in total
# (ERRAND_BONUS x the world's E errands), so among finishers only the time differs; one that
# does not finish pays the cost up to the time limit and misses a bonus, so it ends below any
# finisher: the return is highest for doing every errand soonest.
# Reward units per errand: one errand done is worth 1.
ERRAND_BONUS = 1.0
# Reward units per simulated second while errands remain: 0.01 per 0.1 s control step, so a
# 66.6 s errand run costs 6.66 and a whole 150 s episode 15 (a cost per second, not per step,
# so that the return of a run does not depend on the control step).
TIME_COST_PER_S = 0.1


def _shimmy():
    try:
        import shimmy
    except ImportError:
        raise ImportError('hdca_mj.adapters.gym needs the gym extra: pip install "hdca-mujoco[gym]"') \
            from None
    return shimmy


def observation_bounds(env) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per observation key of the suite's `env`, (low, high) float64 arrays of its shape:

    pose x, y: the world's interior (the floor inside the outer walls); yaw [-pi, pi];
    wheel_speed: unbounded; target_offset, obstacle_offset and blocked_offset: each component
    within +-D, D the diagonal of the box holding the interior, every static box and every
    target site (a courier is inside the interior); free_distance [0, 1 m]; serviced,
    errands_done, blocked_seen, team_served, request_seen [0, 1]; refused [0, 2];
    request_open and requests_served [0, the requests declared]; carrying: the least and greatest count
    the world's errand effects can reach (each target serves a courier at most once); with
    several couriers courier_seen and target_busy [0, 1], courier_offset within +-the sensing
    range, courier_heading [-pi, pi], courier_velocity unbounded; time [0, time limit].
    """
    physics, task = env.physics, env.task
    world = physics.world
    (xlo, ylo), (xhi, yhi) = world.interior
    boxes = physics.boxes
    # each box's half extent along x and y (rotated boxes: |R| half)
    reach = np.einsum("nij,nj->ni", np.abs(boxes.rot), boxes.half[:, :2])
    targets = np.asarray(physics.target_positions())[:, :2]
    lo = np.min([[xlo, ylo], (boxes.center[:, :2] - reach).min(axis=0), targets.min(axis=0)],
                axis=0)
    hi = np.max([[xhi, yhi], (boxes.center[:, :2] + reach).max(axis=0), targets.max(axis=0)],
                axis=0)
    d = float(np.hypot(*(hi - lo)))
    inf = math.inf
    # carrying: every target's effect applies at most once per courier, in any order
    item_lo = list(world.initial_carrying)
    item_hi = list(world.initial_carrying)
    adds_lo = [0.0] * len(item_lo)
    adds_hi = [0.0] * len(item_lo)
    for errand in world.target_errand:
        item = world.errand_item[errand]
        effect, amount = world.errand_effect[errand]
        if effect == "set":
            item_lo[item] = min(item_lo[item], amount)
            item_hi[item] = max(item_hi[item], amount)
        elif amount < 0:
            adds_lo[item] += amount
        else:
            adds_hi[item] += amount
    carrying = (np.add(item_lo, adds_lo), np.add(item_hi, adds_hi))
    # the last step's time: the step count where dm-control ends the episode
    steps = float(env._step_limit)  # pylint: disable=protected-access
    time_limit = (inf if math.isinf(steps)
                  else round(math.ceil(steps - 1e-6) * float(env.control_timestep()), 9))
    book = getattr(task, "requests", None)
    n_requests = float(len(book.times)) if book is not None else 0.0
    from hdca_mj.suite import traffic
    sensing_range = traffic.parameter("sensing", "courier_range")
    per_row = {
        "pose": ([xlo, ylo, -math.pi], [xhi, yhi, math.pi]),
        "wheel_speed": (-inf, inf),
        "target_offset": (-d, d),
        "obstacle_offset": (-d, d),
        "free_distance": (0.0, sensing.FREE_DISTANCE_RANGE),
        "serviced": (0.0, 1.0),
        "errands_done": (0.0, 1.0),
        "carrying": carrying,
        "refused": (0.0, 2.0),
        "blocked_seen": (0.0, 1.0),
        "blocked_offset": (-d, d),
        # several couriers (hdca_mj.suite.traffic): the others within the sensing range
        "courier_seen": (0.0, 1.0),
        "courier_offset": (-sensing_range, sensing_range),
        "courier_heading": (-math.pi, math.pi),
        "courier_velocity": (-inf, inf),
        "target_busy": (0.0, 1.0),
        # team errands: a teammate served the errand here (the desk's word)
        "team_served": (0.0, 1.0),
        # requests over time (hdca_mj.suite.requests): at most every declared request
        "request_seen": (0.0, 1.0),
        "request_open": (0.0, n_requests),
        "requests_served": (0.0, n_requests),
        "time": (0.0, time_limit),
    }
    out = {}
    for key, spec in env.observation_spec().items():
        if key not in per_row:
            raise KeyError(f"observation {key!r}: no bounds known (task {type(task).__name__})")
        low, high = per_row[key]
        shape = spec.shape
        # per-row bounds (pose, carrying) broadcast along the leading courier axis
        out[key] = (np.broadcast_to(np.asarray(low, float), shape).copy(),
                    np.broadcast_to(np.asarray(high, float), shape).copy())
    return out


@functools.cache
def _env_class():
    shimmy = _shimmy()
    import gymnasium
    from gymnasium import spaces

    class CourierErrandsEnv(shimmy.DmControlCompatibilityV0):
        """The suite's errands task as a Gymnasium environment (see the module docstring).

        Attributes:
          dm_timestep: the dm_env `TimeStep` of the last reset or step (float64
            observation, the task's own reward): what `HDCAGymPolicy` gives its agents.
        """

        metadata = {"render_modes": ["human", "rgb_array", "depth_array", "multi_camera"],
                    "render_fps": 10}

        def __init__(self, env, render_mode=None, render_kwargs=None):
            # An instance's metadata: Shimmy's __init__ writes render_fps into it (into the
            # class dict otherwise, and as 1000 x the control step).
            self.metadata = dict(type(self).metadata)
            super().__init__(env, render_mode=render_mode, render_kwargs=render_kwargs)
            step = float(env.control_timestep())
            fps = 1.0 / step
            self.metadata["render_fps"] = int(round(fps)) if abs(fps - round(fps)) < 1e-9 \
                else fps
            bounds = observation_bounds(env)
            self.observation_space = spaces.Dict(
                {key: spaces.Box(low.astype(np.float32), high.astype(np.float32),
                                 dtype=np.float32) for key, (low, high) in bounds.items()})
            self._step_cost = TIME_COST_PER_S * step
            self._done_count = None
            self.dm_timestep = None

        def _observe(self, timestep):
            self.dm_timestep = timestep
            return {key: np.asarray(value, dtype=np.float32)
                    for key, value in timestep.observation.items()}

        def reset(self, *, seed=None, options=None):
            gymnasium.Env.reset(self, seed=seed)
            if seed is not None:      # the task draws its random start from this
                self.np_random = np.random.RandomState(seed=seed)
            timestep = self._env.reset()
            if self.render_mode == "human":
                from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer
                self.viewer.close()
                self.viewer = MujocoRenderer(self._env.physics.model.ptr,
                                             self._env.physics.data.ptr)
            done = timestep.observation["errands_done"]
            self._done_count = done.sum(axis=1)
            self._n_errands = done.shape[1]
            return self._observe(timestep), self._info(timestep)

        def step(self, action):
            if self._done_count is None:
                raise RuntimeError("step before reset: call env.reset() first")
            timestep = self._env.step(action)
            count = timestep.observation["errands_done"].sum(axis=1)
            left = self._done_count < self._n_errands        # errands left before this step
            reward = float(np.mean(ERRAND_BONUS * (count - self._done_count)
                                   - self._step_cost * left))
            self._done_count = count
            terminated = bool(timestep.last() and timestep.discount == 0.0)
            truncated = bool(timestep.last() and not terminated)
            if self.render_mode == "human":
                self.viewer.render(self.render_mode)
            return self._observe(timestep), reward, terminated, truncated, \
                self._info(timestep)

        @staticmethod
        def _info(timestep):
            return {"errands_fraction": float(timestep.reward or 0.0),
                    "timestep.discount": timestep.discount,
                    "timestep.step_type": timestep.step_type}

    return CourierErrandsEnv


def make(env_id: str = "courier-errands", render_mode: str | None = None,
         render_kwargs: dict[str, Any] | None = None, environment_kwargs=None,
         time_limit: float | None = None, **task_kwargs):
    """A Gymnasium environment of the suite: `CourierErrandsEnv` (a
    `shimmy.DmControlCompatibilityV0`) around `hdca_mj.suite.load(domain, task, task_kwargs,
    environment_kwargs)`.

    Args:
      env_id: one of `ENV_IDS` ("courier-errands", or its older name "office-errands").
      render_mode: None, "rgb_array", "depth_array", "human" or "multi_camera" (Shimmy's).
      render_kwargs: for `physics.render` (default: camera "top", 480 x 640).
      environment_kwargs: for dm-control's `control.Environment`.
      time_limit: s (default the suite's 150 s): the episode is truncated there.
      **task_kwargs: the task's keyword arguments (world, start, n_robots, start_yaw, ...).

    Raises:
      ValueError: an unknown id (the message names the valid ones) or a bad task kwarg.
      ImportError: without the gym extra.
    """
    if env_id not in ENV_IDS:
        raise ValueError(f"env_id {env_id!r}: valid choices are {', '.join(ENV_IDS)}")
    env_class = _env_class()
    modes = env_class.metadata.get("render_modes", [])
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode {render_mode!r}: valid choices are None, "
                         f"{', '.join(map(repr, modes))}")
    domain, task = ENV_IDS[env_id]
    if time_limit is not None:
        task_kwargs["time_limit"] = time_limit
    env = suite.load(domain, task, task_kwargs=task_kwargs,
                     environment_kwargs=environment_kwargs)
    kwargs = None
    if render_mode in ("rgb_array", "depth_array"):
        kwargs = dict(_RENDER_DEFAULTS, **(render_kwargs or {}))
    elif render_kwargs:
        kwargs = dict(render_kwargs)
    return env_class(env, render_mode=render_mode, render_kwargs=kwargs)


def gym_id(env_id: str) -> str:
    """The Gymnasium id of one of `ENV_IDS`: "hdca_mj/ID-v0"."""
    return f"hdca_mj/{env_id}-v0"


def register() -> None:
    """Registers every id of `ENV_IDS` as "hdca_mj/ID-v0" with Gymnasium (done on import of
    this module when Gymnasium is installed; again does nothing)."""
    import gymnasium
    for env_id in ENV_IDS:
        name = gym_id(env_id)
        if name not in gymnasium.registry:
            gymnasium.register(name, entry_point="hdca_mj.adapters.gym:make",
                               kwargs={"env_id": env_id})


class HDCAGymPolicy:
    """HDCA agents (`hdca_mj.adapters.policy.HDCAPolicy`) driving the couriers of a
    `CourierErrandsEnv`: an observation -> action callable for a Gymnasium loop.

    ```python
    policy = HDCAGymPolicy(env, "AR")
    obs, info = env.reset(seed=0)
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            policy(obs)              # the agents see the last observation (their records)
            break
    print(policy.records()[0]["completion_time_s"])
    ```

    The agents read the environment's own float64 observation of the step (`dm_timestep`),
    not the float32 copy: the run is the same, to the last bit, as the suite's (and
    `rollout.run_errands`' from the same start and heading). `obs` must be that step's
    observation of `env` (a ValueError otherwise); actions are float64, in the action
    space. On the first observation of an episode (time 0) the agents are reset; on the last
    one (terminated or truncated) the action is zero.

    Args:
      env: a `CourierErrandsEnv`, or a Gymnasium wrapper of one (`gymnasium.make`'s).
      kinds: an agent kind ("AR") or one per courier (["AR", "ANR"]).
      domain, coefficients: as `hdca_mj.adapters.policy.HDCAPolicy`'s.
    """

    def __init__(self, env, kinds: str | Sequence[str] = "AR", domain=None,
                 coefficients: Mapping | str | Path | None = None):
        from hdca_mj.adapters.policy import HDCAPolicy
        base = getattr(env, "unwrapped", env)
        if not isinstance(base, _env_class()):
            raise ValueError(f"env {type(base).__name__}: expected a CourierErrandsEnv "
                             "(hdca_mj.gym.make or gymnasium.make('hdca_mj/...'))")
        self.env = base
        self.policy = HDCAPolicy(domain, kinds, base._env,  # pylint: disable=protected-access
                                 coefficients)

    def __call__(self, obs) -> np.ndarray:
        timestep = self.env.dm_timestep
        if timestep is None:
            raise ValueError("obs: the environment has not been reset")
        if not np.array_equal(np.float32(timestep.observation["time"]), obs["time"]):
            raise ValueError(f"obs at time {float(obs['time'][0]):g} s: not the "
                             "environment's current observation (at "
                             f"{float(timestep.observation['time'][0]):g} s)")
        return self.policy(timestep)

    act = __call__

    @property
    def agents(self):
        return self.policy.agents

    @property
    def finished(self) -> bool:
        return self.policy.finished

    def records(self) -> list[dict]:
        return self.policy.records()


try:
    register()
except ImportError:       # no gym extra: make() says how to install it
    pass
