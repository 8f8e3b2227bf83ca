"""HDCA agents as a dm_env policy: a `TimeStep -> action` callable for your own loop.

```python
import hdca_mj
env = hdca_mj.suite.load("courier", "errands", task_kwargs={"start": "I12", "start_yaw": 0.0})
policy = hdca_mj.policy(None, ["AR"], env)
ts = env.reset()
while True:
    action = policy(ts)          # also on the last step: the last completion is seen
    if ts.last():
        break
    ts = env.step(action)
print(policy.records()[0]["sequence"])
```

The policy drives one courier per agent kind, in courier order. On a `FIRST` time step it
resets its agents (a new episode, the viewer's restart); on a `LAST` one it lets every agent
see the final observation (the service that ended the episode) and returns a zero action.
It works with `dm_control.viewer.launch(env, policy=policy)` and any loop that calls it on
every time step. The environment's control step must be the domain's `cognition.dt`: the
agent integrates its cognition over one control step per call.

A kind that learns (AL, AH, ABI) needs its learned coefficients: a file written by
`hdca train` or a dict from `hdca_mj.harness.train`. The policy never trains (the adapters
know nothing of experiments); the command line trains first where none are given.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from hdca_mj import rollout
from hdca_mj.agent.domain import Domain, DomainError, load_domain
from hdca_mj.agent.learning import load_learned

# Learned coefficients: one set (a dict as `hdca_mj.harness.train` gives it, or a file
# `hdca train` wrote) for every kind that learns, or a set per kind ({"AL": set}).
Coefficients = Mapping | str | Path
Learned = Coefficients | Mapping[str, Coefficients]


class HDCAPolicy:
    """HDCA agents driving the couriers of a courier errands environment.

    Attributes:
      agents: the `HDCAAgent`s, courier order (their `trace()`, `transitions`, `completed`).
      domain: the domain they run.
    """

    def __init__(self, domain: Domain | str | Path | None, kinds: str | Sequence[str], env,
                 learned: Learned | None = None):
        self.domain = domain if isinstance(domain, Domain) else load_domain(domain)
        kinds = [kinds] if isinstance(kinds, str) else list(kinds)
        physics = getattr(env, "physics", None)
        if physics is None or not hasattr(physics, "world_map"):
            raise ValueError(f"env {type(env).__name__}: expected an office errands "
                             "environment (hdca_mj.suite.load('office', 'errands', ...))")
        n = physics.n_couriers()
        if len(kinds) != n:
            raise ValueError(f"kinds {kinds}: the environment has {n} courier(s); give one "
                             "agent kind per courier")
        rollout.check_control_step(env, self.domain)
        per_agent = learned_per_courier(self.domain, kinds, learned)
        world_map = physics.world_map()
        self.agents = [rollout.make_agent(self.domain, kind, world_map, per_agent[k], courier=k)
                       for k, kind in enumerate(kinds)]
        spec = env.action_spec()
        self._normalized = spec.name.split(",")[0].endswith("_v")
        self._wheel_limit = physics.wheel_speed_limit
        self._action = np.zeros(spec.shape)
        self.start: Any = None

    def reset(self) -> None:
        """A new episode: every agent back to its initial state (the viewer calls this)."""
        for agent in self.agents:
            agent.reset()

    def __call__(self, timestep) -> np.ndarray:
        if timestep.first():
            self.reset()
            self.start = tuple(float(v) for v in timestep.observation["pose"][0, :2])
        obs = timestep.observation
        action = self._action
        for k, agent in enumerate(self.agents):
            action[3 * k:3 * k + 3] = agent.step(obs)
        if timestep.last():
            return np.zeros_like(action)
        if self._normalized:
            return normalized_action(action, self._wheel_limit)
        return action.copy()

    @property
    def finished(self) -> bool:
        """Every agent is finished (no remaining task has a positive intention)."""
        return all(a.finished for a in self.agents)

    def records(self) -> list[dict]:
        """Per agent: kind, completion time, tasks done with their times, transitions."""
        return [agent_record(a) for a in self.agents]

    def traces(self) -> list[dict]:
        """Per agent, its activation trace (`HDCAAgent.trace()`)."""
        return [a.trace() for a in self.agents]

    def status(self) -> list[str]:
        """One line per agent: kind, current mode, tasks done (the viewer's status text)."""
        tasks = self.domain.tasks
        lines = []
        for a in self.agents:
            mode = ("start" if a.mode is None else "finished" if a.finished
                    else tasks[a.mode])
            done = ", ".join(f"{n} {t:.1f}s" for n, t in a.completed) or "-"
            lines.append(f"{a.kind.name}: {mode}; done {done}")
        return lines


def agent_record(agent) -> dict:
    """An agent's record as the policies give it: kind, whether it finished, completion
    time, tasks done with their times, their sequence, transitions."""
    tasks = agent.tasks_record()
    return {"agent": agent.kind.name, "finished": agent.finished,
            "completion_time_s": agent.finish_time, "tasks": tasks,
            "sequence": [t["name"] for t in tasks],
            "transitions": [t.to_dict() for t in agent.transitions]}


def normalized_action(action: np.ndarray, wheel_limit: float) -> np.ndarray:
    """Wheel-speed actions (left, right, service per courier) as the normalised action
    space's (v / v_max, omega / omega_max, service > 0): a new array."""
    out = action.copy()
    left, right = action[0::3], action[1::3]
    out[0::3] = (left + right) / (2.0 * wheel_limit)
    out[1::3] = (right - left) / (2.0 * wheel_limit)
    out[2::3] = np.where(action[2::3] > 0.5, 1.0, -1.0)
    return out


def learned_per_courier(domain: Domain, kinds: Sequence[str],
                        learned: Learned | None) -> list[Mapping | None]:
    """Per courier the learned coefficients its kind runs with (None for a kind that learns
    nothing); a file is read and checked against the domain once. A kind that learns and is
    given none is a one-line ValueError saying how to get them."""
    for kind in kinds:
        domain.agent(kind)                      # an unknown kind: DomainError
    if learned is None:
        per_kind: Mapping = {}
    elif isinstance(learned, (str, Path)) or "format" in learned:   # one set for all
        per_kind = {kind: learned for kind in kinds}
    else:
        per_kind = learned
        for kind in per_kind:
            if kind not in domain.agents:
                raise DomainError(f"learned: {kind!r}: valid choices are the agent kinds "
                                  f"{', '.join(domain.agents)}")
    loaded: dict[Any, Mapping] = {}
    out: list[Mapping | None] = []
    for kind in kinds:
        rules = domain.agent(kind).learning
        if not rules:
            out.append(None)
            continue
        given = per_kind.get(kind)
        if given is None:
            raise ValueError(
                f"agent {kind} learns ({', '.join(rules)}) and no learned coefficients were "
                f"given: pass learned={{'{kind}': FILE or dict}}, from `hdca train EXPERIMENT "
                f"--out {kind.lower()}.json` (an experiment whose learner is {kind}, e.g. "
                f"{_EXAMPLE.get(tuple(sorted(rules)), 'hbi')}) or "
                f"hdca_mj.harness.train(hdca_mj.harness.defining_experiment('{kind}'))")
        if isinstance(given, (str, Path)):
            key = str(given)
            if key not in loaded:
                loaded[key] = load_learned(given, domain)
            given = loaded[key]
        out.append(given)
    return out


# The office's experiment for a kind's learning rules (the message's example).
_EXAMPLE = {("bi", "hebbian"): "hbi", ("bi",): "bi", ("hebbian",): "hebbian"}


def policy(domain: Domain | str | Path | None, kinds: str | Sequence[str], env,
           learned: Learned | None = None) -> HDCAPolicy:
    """HDCA agents of `kinds` (one per courier of `env`) as a `TimeStep -> action` callable.

    Args:
      domain: a `Domain`, a domain file, or None for tasks/office_errands.toml.
      kinds: an agent kind ("AR") or one per courier (["AR", "ANR", "AL"]).
      env: a courier errands environment (`hdca_mj.suite.load("courier", "errands", ...)`),
        physical or normalised actions; its control step must be the domain's cognition.dt.
      learned: the learned coefficients of the kinds that learn (AL, AH, ABI): a file written
        by `hdca train` or the dict `hdca_mj.harness.train` gives, for every such kind, or
        one per kind ({"AL": "al.json"}). Kinds that learn nothing need none.

    Raises:
      ValueError (one line): a control step other than the domain's, a courier count other
        than len(kinds), an environment that is not the office's, a kind that learns given
        no coefficients (the message says how to get them).
      DomainError: an unknown kind, or coefficients that do not fit the domain.
    """
    return HDCAPolicy(domain, kinds, env, learned)
