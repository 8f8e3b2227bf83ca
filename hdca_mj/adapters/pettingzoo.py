"""The courier suite as a PettingZoo `ParallelEnv`: one agent per courier
(`pip install "hdca-mujoco[pettingzoo]"`).

```python
import hdca_mj.pettingzoo

env = hdca_mj.pettingzoo.parallel_env(n_robots=2, start="I12", render_mode="rgb_array")
obs, infos = env.reset(seed=0)     # the seed draws the start heading (and a random start)
while env.agents:
    actions = {agent: env.action_space(agent).sample() for agent in env.agents}
    obs, rewards, terminations, truncations, infos = env.step(actions)
frame = env.render()               # the top camera, 480 x 640 x 3
```

Agents "courier0" .. "courier{n-1}" (n = `n_robots`, 1..3), all in one world of the suite
(`hdca_mj.suite.load("courier", "errands", ...)`; the layout is `hdca_mj.suite.task.Errands`'):

* observations: per courier a `Dict` of float32 `Box`es: its row of every observation key
  that has the leading courier axis (pose, wheel_speed, target_offset, ...; whatever the task
  observes per courier), plus the shared `time`, bounded as the Gymnasium adapter's
  (`hdca_mj.gym.observation_bounds`);
* actions: per courier its (3,) slice of the suite's action spec (left and right wheel speed
  and a service request; (v, omega, service) in [-1, 1] with `normalized_actions=True`);
* rewards: per courier the Gymnasium adapter's rule: `ERRAND_BONUS` per errand it gets done,
  minus `TIME_COST_PER_S` per simulated second while it has errands left;
* terminations: a courier that has done all its errands terminates and leaves `agents`; the
  others go on, the finished one standing still (commanded at rest); truncations at the time
  limit (`time_limit`, 150 s);
* infos: per courier `errands_done` (a count) and `errands_fraction`;
* team errands (`team_errands=True`): `errands_done` is the team's, so every courier is
  rewarded for each errand any of them gets done and all terminate together; the extra key
  `team_served` is bounded [0, 1]. Requests over time are refused (one-line ValueError):
  an agent would terminate with its errands, before later requests arrive;
* `metadata["render_fps"]`: the control rate (10 for the 0.1 s control step).

**HDCA agents and your controllers together.** `HDCAPolicies(env, {"courier0": "AR",
"courier1": "ANR"})` drives the couriers it is given; you give the actions of the others:

```python
import numpy as np
import hdca_mj.pettingzoo

env = hdca_mj.pettingzoo.parallel_env(n_robots=3, start="I12", start_yaw=0.0)
hdca = hdca_mj.pettingzoo.HDCAPolicies(env, {"courier0": "AR", "courier1": "ANR"})
obs, infos = env.reset(seed=0)
while env.agents:
    actions = hdca(obs)                       # courier0, courier1 (those still going)
    if "courier2" in env.agents:              # yours: here, a courier that turns in place
        actions["courier2"] = np.array([-5.0, 5.0, 0.0])
    obs, rewards, terminations, truncations, infos = env.step(actions)
hdca(obs)                                     # the last observation: the agents' records
print(hdca.records()["courier0"]["sequence"])
```
"""
from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

import hdca_mj  # noqa: F401  (MUJOCO_GL before mujoco is imported)
from hdca_mj import suite
from hdca_mj.adapters.gym import (_RENDER_DEFAULTS, ERRAND_BONUS, TIME_COST_PER_S,
                                  observation_bounds)

try:
    from pettingzoo import ParallelEnv as _ParallelEnv
except ImportError:          # no pettingzoo extra: parallel_env() says how to install it
    _ParallelEnv = object

# Observation keys every courier shares (no leading courier axis); every other key of the
# suite's observation has one, and each courier observes its own row of it.
SHARED_KEYS = ("time",)
RENDER_MODES = ("rgb_array",)


def agent_name(k: int) -> str:
    """The PettingZoo agent of courier k: "courier{k}"."""
    return f"courier{k}"


def _require_pettingzoo():
    if _ParallelEnv is object:
        raise ImportError("hdca_mj.pettingzoo needs the pettingzoo extra: "
                          'pip install "hdca-mujoco[pettingzoo]"')


def _choices(names) -> str:
    return ", ".join(map(repr, names))


class CourierErrandsParallelEnv(_ParallelEnv):
    """The suite's errands task as a PettingZoo `ParallelEnv` (see the module docstring).

    Attributes:
      dm_env: the suite's dm-control environment it steps.
      dm_timestep: the dm_env `TimeStep` of the last reset or step (float64, every
        courier's rows): what `HDCAPolicies` gives its agents.
      possible_agents: "courier0" .. "courier{n-1}"; `agents`: those still going.
      observed: the agents of the last observations returned (those that were going in the
        last step, or all after a reset): the couriers whose agents `HDCAPolicies` steps.
    """

    metadata = {"name": "hdca_mj_courier_errands_v0", "render_modes": list(RENDER_MODES),
                "render_fps": 10, "is_parallelizable": True}

    def __init__(self, dm_env, render_mode: str | None = None,
                 render_kwargs: Mapping[str, Any] | None = None):
        _require_pettingzoo()
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode {render_mode!r}: valid choices are None, "
                             f"{_choices(RENDER_MODES)}")
        if getattr(dm_env.task, "requests", None) is not None:
            raise ValueError("events: requests over time (type requests) are not supported "
                             "by the PettingZoo adapter (an agent terminates when the "
                             "errands are done, before later requests arrive); use the "
                             "Gymnasium adapter or the suite")
        self.dm_env = dm_env
        self.render_mode = render_mode
        self._render_kwargs = dict(_RENDER_DEFAULTS, **(render_kwargs or {}))
        n = dm_env.physics.n_couriers()
        self._n = n
        self.possible_agents = [agent_name(k) for k in range(n)]
        self._index = {agent: k for k, agent in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        step = float(dm_env.control_timestep())
        fps = 1.0 / step
        self.metadata = dict(type(self).metadata)
        self.metadata["render_fps"] = (int(round(fps)) if abs(fps - round(fps)) < 1e-9
                                       else fps)
        self._step_cost = TIME_COST_PER_S * step
        spec = dm_env.observation_spec()
        for key, value in spec.items():
            if key not in SHARED_KEYS and (not value.shape or value.shape[0] != n):
                raise ValueError(f"observation {key!r} of shape {value.shape}: expected a "
                                 f"leading courier axis of {n} (or a key of SHARED_KEYS)")
        self._keys = list(spec)
        self._bounds = observation_bounds(dm_env)
        action = dm_env.action_spec()
        self._action_low = np.asarray(action.minimum, float).reshape(n, 3)
        self._action_high = np.asarray(action.maximum, float).reshape(n, 3)
        self._done_count: np.ndarray | None = None
        self._n_errands = 0
        self.dm_timestep = None
        # The couriers of the last observations returned (those that acted in that step).
        self.observed: list[str] = []
        # One space object per agent (PettingZoo's API test asks for the same object on
        # every call): cached per instance, so that a cache on the class does not keep every
        # environment (and its MuJoCo model) alive.
        self.observation_space = functools.lru_cache(maxsize=None)(self.observation_space)
        self.action_space = functools.lru_cache(maxsize=None)(self.action_space)

    # ------------------------------------------------------------------------- spaces
    def _courier(self, agent) -> int:
        k = self._index.get(agent) if isinstance(agent, str) else None
        if k is None:
            raise ValueError(f"agent {agent!r}: valid choices are "
                             f"{_choices(self.possible_agents)}")
        return k

    def observation_space(self, agent: str):
        """The agent's `Dict` of float32 `Box`es: its row of every per-courier key, and
        `time` (the same object on every call)."""
        from gymnasium import spaces
        k = self._courier(agent)
        boxes = {}
        for key in self._keys:
            low, high = self._bounds[key]
            if key not in SHARED_KEYS:
                low, high = low[k], high[k]
            boxes[key] = spaces.Box(low.astype(np.float32), high.astype(np.float32),
                                    dtype=np.float32)
        return spaces.Dict(boxes)

    def action_space(self, agent: str):
        """The agent's float64 `Box` (3,): its slice of the suite's action spec (the same
        object on every call)."""
        from gymnasium import spaces
        k = self._courier(agent)
        return spaces.Box(self._action_low[k].copy(), self._action_high[k].copy(),
                          dtype=np.float64)

    # -------------------------------------------------------------------------- episode
    def reset(self, seed: int | None = None, options: dict | None = None):
        """A new episode: every courier back at the start. `seed` seeds the task's random
        state (the start heading, a random start) as `hdca_mj.gym`'s `reset(seed=)` does;
        None goes on from the current one. `options` is not used."""
        if seed is not None:     # as Shimmy's np_random setter: the task's RandomState
            task = self.dm_env.task
            task._random = np.random.RandomState(seed=seed)  # pylint: disable=protected-access
        timestep = self.dm_env.reset()
        self.agents = list(self.possible_agents)
        done = timestep.observation["errands_done"]
        self._done_count = done.sum(axis=1)
        self._parked: list[int] = []
        self._n_errands = done.shape[1]
        return self._observe(timestep, self.agents), self._infos(self.agents)

    def step(self, actions: Mapping[str, Any]):
        """One control step of every courier. `actions`: one (3,) action per agent still
        going (`agents`); one of an agent that has finished is ignored (it stands still).

        Raises:
          ValueError (one line): an unknown agent, a going agent without an action, an
            action of another shape or not finite numbers.
          RuntimeError: before `reset`, or after every courier finished.
        """
        if self._done_count is None:
            raise RuntimeError("step before reset: call env.reset() first")
        if not self.agents:
            raise RuntimeError("step with no agent going (every courier finished or the "
                               "time ran out): call env.reset()")
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            raise ValueError(f"actions for agent {unknown[0]!r}: valid choices are "
                             f"{_choices(self.possible_agents)}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions: none for {_choices(missing)}; give one for every "
                             f"agent going ({_choices(self.agents)})")
        action = np.zeros(3 * self._n)      # a finished courier: at rest, no service
        if self._n > 1:                     # ... and off the floor, out of the others' way
            for k in self._parked:
                self.dm_env.physics.park_courier(k)
        for agent in self.agents:
            k = self._index[agent]
            try:
                value = np.asarray(actions[agent], dtype=float)
            except (TypeError, ValueError):
                value = None
            if value is None or value.shape != (3,):
                raise ValueError(f"action of {agent} {actions[agent]!r}: expected shape (3,) "
                                 "(left, right, service)".replace("\n", " "))
            action[3 * k:3 * k + 3] = value
        timestep = self.dm_env.step(action)
        count = timestep.observation["errands_done"].sum(axis=1)
        live = self.agents
        rewards, terminations, truncations = {}, {}, {}
        for agent in live:
            k = self._index[agent]
            left = self._done_count[k] < self._n_errands   # errands left before this step
            rewards[agent] = float(ERRAND_BONUS * (count[k] - self._done_count[k])
                                   - self._step_cost * left)
            terminations[agent] = bool(count[k] >= self._n_errands)
            truncations[agent] = bool(timestep.last() and not terminations[agent])
        self._done_count = count
        observations = self._observe(timestep, live)
        infos = self._infos(live)
        self.agents = [a for a in live if not (terminations[a] or truncations[a])]
        self._parked = [self._index[a] for a in self.possible_agents if a not in self.agents]
        return observations, rewards, terminations, truncations, infos

    def _observe(self, timestep, agents) -> dict[str, dict[str, np.ndarray]]:
        self.dm_timestep = timestep
        self.observed = list(agents)
        obs = timestep.observation
        shared = {key: np.asarray(obs[key], dtype=np.float32) for key in SHARED_KEYS
                  if key in obs}
        out = {}
        for agent in agents:
            k = self._index[agent]
            row = {}
            for key in self._keys:
                row[key] = (shared[key].copy() if key in shared
                            else np.asarray(obs[key][k], dtype=np.float32))
            out[agent] = row
        return out

    def _infos(self, agents) -> dict[str, dict]:
        out = {}
        for agent in agents:
            done = int(self._done_count[self._index[agent]])
            out[agent] = {"errands_done": done,
                          "errands_fraction": done / self._n_errands if self._n_errands
                          else 1.0}
        return out

    # ------------------------------------------------------------------------ rendering
    def render(self):
        """The top camera as an (H, W, 3) uint8 array with render_mode "rgb_array" (480 x
        640, or `render_kwargs`' camera_id, height, width); None without a render mode."""
        if self.render_mode is None:
            import gymnasium
            gymnasium.logger.warn("render() without a render_mode: give "
                                  "render_mode='rgb_array' to parallel_env")
            return None
        return self.dm_env.physics.render(**self._render_kwargs)

    def close(self):
        self.dm_env.close()


def parallel_env(world: Any = None, n_robots: int = 2, start: Any = None,
                 time_limit: float | None = None, render_mode: str | None = None,
                 normalized_actions: bool = False,
                 render_kwargs: Mapping[str, Any] | None = None,
                 environment_kwargs: Mapping[str, Any] | None = None,
                 **task_kwargs) -> CourierErrandsParallelEnv:
    """The suite's errands task as a PettingZoo `ParallelEnv`, one agent per courier.

    Args:
      world: a shipped world's name or a manifest path (None: the office).
      n_robots: the couriers, 1..3.
      start: an intersection name, an (x, y) hallway point or "random" (None: the world's
        default start).
      time_limit: s (None: the suite's 150 s): every courier still going is truncated there.
      render_mode: None or "rgb_array" (the top camera).
      normalized_actions: actions (v, omega, service) in [-1, 1] instead of wheel speeds.
      render_kwargs: for `physics.render` (default: camera "top", 480 x 640).
      environment_kwargs: for dm-control's `control.Environment`.
      **task_kwargs: the task's other keyword arguments (start_yaw, events,
        control_timestep, service_radius, ...; `hdca_mj.suite.courier.errands`).

    Raises:
      ValueError (one line, naming the valid choices): a bad render_mode or task argument.
      ImportError: without the pettingzoo extra.
    """
    _require_pettingzoo()
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode {render_mode!r}: valid choices are None, "
                         f"{_choices(RENDER_MODES)}")
    kwargs = dict(task_kwargs, world=world, n_robots=n_robots,
                  normalized_actions=normalized_actions)
    if start is not None:           # None: the task's own default (the world's start)
        kwargs["start"] = start
    if time_limit is not None:
        kwargs["time_limit"] = time_limit
    env = suite.load("courier", "errands", task_kwargs=kwargs,
                     environment_kwargs=dict(environment_kwargs or {}))
    return CourierErrandsParallelEnv(env, render_mode=render_mode, render_kwargs=render_kwargs)


class HDCAPolicies:
    """HDCA agents driving some or all couriers of a `CourierErrandsParallelEnv`: an
    observations -> actions callable (dicts keyed by agent) for a PettingZoo loop.

    Call it on every step's observations, and once more on the last ones (after the loop:
    that is where an agent sees the service that ended its run). It returns an action for
    each of its couriers still going (`env.agents`); you add those of the others. The agents
    read the environment's own float64 observation of the step (`env.dm_timestep`, every
    courier's rows), not the float32 copies, so a run is the suite's to the last bit: the
    same completion times and task sequences as `hdca_mj.rollout.rollout` with the same
    agents from the same start (tests/test_pettingzoo.py). `observations` must be that
    step's (a ValueError otherwise). On the first observations of an episode the agents are
    reset; a second call on the same step's observations returns the same actions without
    stepping the agents again. An agent whose courier has finished is not stepped any more.

    A courier terminates when it has done all its errands: an agent that would go on (a
    redundant task after the last errand) is stopped there.

    Args:
      env: a `CourierErrandsParallelEnv` (`parallel_env(...)`).
      kinds: {agent: kind} for the couriers the agents drive ({"courier0": "AR"}); an agent
        kind ("AR") for every courier, or one per courier in order (["AR", "ANR"]).
      domain: a `Domain`, a domain file, or None for tasks/office_errands.toml.
      coefficients: the learned coefficients of the kinds that learn, as
        `hdca_mj.policy`'s `learned`.

    Raises:
      ValueError (one line): an unknown agent, a count of kinds other than the couriers', a
        control step other than the domain's, a kind that learns given no coefficients.
      DomainError: an unknown kind.

    Attributes:
      agents: {agent name: `HDCAAgent`} (their `trace()`, `transitions`, `completed`).
      kinds: {agent name: kind}.
      domain: the domain they run.
    """

    def __init__(self, env, kinds: Mapping[str, str] | str | Sequence[str] = "AR",
                 domain=None, coefficients: Mapping | str | Path | None = None):
        from hdca_mj import rollout
        from hdca_mj.adapters.policy import learned_per_courier
        from hdca_mj.agent.domain import Domain, load_domain
        base = getattr(env, "unwrapped", env)
        if not isinstance(base, CourierErrandsParallelEnv):
            raise ValueError(f"env {type(base).__name__}: expected a "
                             "CourierErrandsParallelEnv (hdca_mj.pettingzoo.parallel_env)")
        self.env = base
        agents = base.possible_agents
        if isinstance(kinds, str):
            kinds = {agent: kinds for agent in agents}
        elif not isinstance(kinds, Mapping):
            kinds = list(kinds)
            if len(kinds) != len(agents):
                raise ValueError(f"kinds {kinds}: the environment has {len(agents)} "
                                 "courier(s); give one agent kind per courier, or "
                                 "{agent: kind} for some")
            kinds = dict(zip(agents, kinds))
        couriers = {agent: base._courier(agent)  # pylint: disable=protected-access
                    for agent in kinds}
        self.kinds = dict(kinds)
        self.domain = domain if isinstance(domain, Domain) else load_domain(domain)
        dm_env = base.dm_env
        rollout.check_control_step(dm_env, self.domain)
        per_agent = learned_per_courier(self.domain, list(self.kinds.values()), coefficients)
        world_map = dm_env.physics.world_map()
        self.agents = {agent: rollout.make_agent(self.domain, kind, world_map, per_agent[i],
                                                 courier=couriers[agent])
                       for i, (agent, kind) in enumerate(self.kinds.items())}
        self._normalized = dm_env.action_spec().name.split(",")[0].endswith("_v")
        self._wheel_limit = dm_env.physics.wheel_speed_limit
        self._last = None
        self._actions: dict[str, np.ndarray] = {}

    def __call__(self, observations: Mapping[str, Mapping[str, np.ndarray]]
                 ) -> dict[str, np.ndarray]:
        from hdca_mj.adapters.policy import normalized_action
        env = self.env
        timestep = env.dm_timestep
        if timestep is None:
            raise ValueError("observations: the environment has not been reset")
        now = np.float32(timestep.observation["time"][0])
        for agent, obs in observations.items():
            time = obs.get("time") if isinstance(obs, Mapping) else None
            if time is None or np.float32(time[0]) != now:
                got = "no time" if time is None else f"time {float(time[0]):g} s"
                raise ValueError(f"observations of {agent} ({got}): not the environment's "
                                 f"current ones (at {float(now):g} s)")
        if timestep is self._last:
            return {a: v.copy() for a, v in self._actions.items()}
        self._last = timestep
        if timestep.first():
            for agent in self.agents.values():
                agent.reset()
        observed = set(env.observed)
        going = set(env.agents)
        actions = {}
        for name, agent in self.agents.items():
            if name not in observed:
                continue                   # finished before this step: no longer stepped
            action = agent.step(timestep.observation)
            if name in going:
                if self._normalized:
                    action = normalized_action(np.asarray(action, float), self._wheel_limit)
                actions[name] = np.array(action, dtype=np.float64)
        self._actions = actions
        return {a: v.copy() for a, v in actions.items()}

    act = __call__

    @property
    def finished(self) -> bool:
        """Every agent is finished (no remaining task has a positive intention)."""
        return all(a.finished for a in self.agents.values())

    def records(self) -> dict[str, dict]:
        """Per agent (keyed by agent name): kind, completion time, tasks done with their
        times, their sequence, transitions."""
        from hdca_mj.adapters.policy import agent_record
        return {name: agent_record(a) for name, a in self.agents.items()}

    def traces(self) -> dict[str, dict]:
        """Per agent, its activation trace (`HDCAAgent.trace()`)."""
        return {name: a.trace() for name, a in self.agents.items()}
