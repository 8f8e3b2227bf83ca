"""Rollouts: the one place where the office world and HDCA agents meet.

The suite knows nothing of BDI and the agent nothing of MuJoCo; a rollout builds the world,
hands each agent its courier's observations, concatenates their actions, and records what
happened: the run record (a JSON-able dict) and each agent's activation trace.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from hdca_mj import suite
from hdca_mj.agent import HDCAAgent
from hdca_mj.agent.domain import Domain
from hdca_mj.agent.learning import coefficients_for, redundant_count

DEFAULT_TIME_LIMIT = 150.0  # s; a run not finished by then is a timeout
CONTACT_CHECK_CLEARANCE = 0.02  # m; below this clearance, contacts are counted too


@dataclasses.dataclass
class RunResult:
    record: dict
    trace: dict


def start_value(start: Any) -> Any:
    """A start as given on the command line or in a file: a name, or an (x, y) pair."""
    if isinstance(start, str) and "," in start:
        try:
            return tuple(float(v) for v in start.split(","))
        except ValueError:
            raise ValueError(f"start {start!r}: an intersection name (I00..I33) or 'x,y' in "
                             "metres") from None
    if isinstance(start, (list, tuple)):
        return tuple(float(v) for v in start)
    return start


def check_control_step(env, domain: Domain) -> None:
    """A one-line ValueError unless the environment's control step is the domain's
    cognition.dt (an agent integrates its cognition over one control step per tick)."""
    dt = float(domain.param("cognition", "dt"))
    step = float(env.control_timestep())
    if abs(step - dt) > 1e-9:
        raise ValueError(f"control_timestep {step:g} s of the environment differs from the "
                         f"domain's cognition.dt {dt:g} s: load the suite with "
                         f"control_timestep={dt:g}")


def make_env(start: Any, n_robots: int = 1, time_limit: float = DEFAULT_TIME_LIMIT,
             start_yaw: float = 0.0, control_timestep: float | None = None,
             domain: Domain | None = None):
    """The office errands environment for agent rollouts (the agent decides when it is done).

    `control_timestep` must equal the agent's cognitive step (domain `cognition.dt`); by
    default it is the domain's (with `domain`) or the suite's (the same 0.1 s). With `domain`,
    another control step is a ValueError."""
    if control_timestep is None:
        control_timestep = (domain.param("cognition", "dt") if domain is not None
                            else suite.office.DEFAULT_CONTROL_TIMESTEP)
    env = suite.load("office", "errands",
                      task_kwargs={"start": start_value(start), "n_robots": n_robots,
                                   "time_limit": time_limit, "start_yaw": start_yaw,
                                   "control_timestep": control_timestep,
                                   "terminate_when_done": False})
    if domain is not None:
        check_control_step(env, domain)
    return env


def rollout(env, agents: Sequence[Any], on_step: Callable | None = None) -> dict:
    """Runs `agents` (one per courier, in courier order) until all finish or time runs out.

    Args:
      env: an office errands environment with len(agents) couriers.
      agents: objects with `step(observation) -> (3,) action` and a `finished` flag.
      on_step: called as on_step(env, timestep, agents) after reset and after every step.

    Returns a dict with `timeout` (bool), `min_clearance_m` (n,), `wall_contacts` (n,) and
    `errands_done` (n, 4) at the end.
    """
    physics = env.physics
    for agent in agents:
        if isinstance(getattr(agent, "domain", None), Domain):
            check_control_step(env, agent.domain)
    robot_radius = physics.office_map()["robot_radius"]
    timestep = env.reset()
    n = len(agents)
    min_clearance = np.full(n, np.inf)
    contacts = np.zeros(n, dtype=int)
    action = np.zeros(3 * n)
    if on_step:
        on_step(env, timestep, agents)
    while True:
        obs = timestep.observation
        for k, agent in enumerate(agents):
            action[3 * k:3 * k + 3] = agent.step(obs)
        if all(a.finished for a in agents):
            break
        timestep = env.step(action)
        # The nearest obstacle point is in the observation: clearance = distance - radius.
        nearest = timestep.observation["obstacle_offset"][:, 0]
        clearance = np.sqrt(np.einsum("ij,ij->i", nearest, nearest)) - robot_radius
        np.minimum(min_clearance, clearance, out=min_clearance)
        # MuJoCo makes a contact only where geoms overlap (margin 0), so contacts need
        # counting only when a courier is that close.
        if clearance.min() < CONTACT_CHECK_CLEARANCE:
            contacts += physics.wall_contacts() > 0
        if on_step:
            on_step(env, timestep, agents)
        if timestep.last():
            break
    return {"timeout": not all(a.finished for a in agents),
            "min_clearance_m": min_clearance, "wall_contacts": contacts,
            "errands_done": timestep.observation["errands_done"].copy()}


def run_record(agent: HDCAAgent, start: Any, outcome: Mapping, k: int = 0) -> dict:
    """The JSON-able record of one agent's run."""
    tasks = agent.tasks_record()
    done_errands = bool(np.all(outcome["errands_done"][k] > 0.5))
    if not agent.finished:
        status = "timeout"
    elif done_errands and outcome["wall_contacts"][k] == 0:
        status = "completed"
    else:
        status = "failed"
    start = start_value(start)
    return {
        "agent": agent.kind.name,
        "start": list(start) if isinstance(start, tuple) else start,
        "status": status,
        "completion_time_s": None if agent.finish_time is None else round(agent.finish_time, 6),
        "tasks": tasks,
        "sequence": [t["name"] for t in tasks],
        "pen_tasks": redundant_count([t["name"] for t in tasks], agent.domain),
        "errands_done": bool(done_errands),
        "transitions": [t.to_dict() for t in agent.transitions],
        "deliberations": sum(t.deliberated for t in agent.transitions),
        "min_clearance_m": round(float(outcome["min_clearance_m"][k]), 4),
        "wall_contact_steps": int(outcome["wall_contacts"][k]),
    }


def make_agent(domain: Domain, kind_name: str, office_map: Mapping,
               learned: Mapping | None = None, courier: int = 0,
               hebbian_c1: float | None = None, coefficients=None) -> HDCAAgent:
    kind = domain.agent(kind_name)
    if coefficients is None:
        coefficients = coefficients_for(domain, kind, learned)
    return HDCAAgent(domain, kind, office_map, coefficients, courier=courier,
                     hebbian_c1=hebbian_c1)


def run_errands(domain: Domain, kind_name: str, start: Any, learned: Mapping | None = None,
                time_limit: float = DEFAULT_TIME_LIMIT, hebbian_c1: float | None = None,
                coefficients=None, env=None) -> tuple[RunResult, HDCAAgent]:
    """One agent's errand run from `start`. Returns the result and the agent (whose
    coefficients, after a run with `hebbian_c1`, carry what Hebbian learning changed)."""
    env = env or make_env(start, 1, time_limit,
                          control_timestep=domain.param("cognition", "dt"))
    agent = make_agent(domain, kind_name, env.physics.office_map(), learned,
                       hebbian_c1=hebbian_c1, coefficients=coefficients)
    outcome = rollout(env, [agent])
    return RunResult(run_record(agent, start, outcome), agent.trace()), agent


def run_together(domain: Domain, kind_names: Sequence[str], start: Any,
                 learned: Mapping | None = None, time_limit: float = DEFAULT_TIME_LIMIT,
                 on_step: Callable | None = None, start_yaw: float = 0.0) -> list[RunResult]:
    """Several agents as couriers of one scene from the same start (they do not interact).

    `learned`: one learned-coefficients dict for every agent, or a list of them (or None),
    one per agent."""
    env = make_env(start, len(kind_names), time_limit, start_yaw=start_yaw,
                   control_timestep=domain.param("cognition", "dt"))
    office_map = env.physics.office_map()
    per_agent = (list(learned) if isinstance(learned, (list, tuple))
                 else [learned] * len(kind_names))
    agents = [make_agent(domain, name, office_map, per_agent[k], courier=k)
              for k, name in enumerate(kind_names)]
    outcome = rollout(env, agents, on_step)
    return [RunResult(run_record(a, start, outcome, k), a.trace())
            for k, a in enumerate(agents)]
