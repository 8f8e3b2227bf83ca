"""Rollouts: the one place where the office world and HDCA agents meet.

The suite knows nothing of BDI and the agent nothing of MuJoCo; a rollout builds the world,
hands each agent its courier's observations, concatenates their actions, and records what
happened: the run record (a JSON-able dict) and each agent's activation trace.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import operator
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from dm_control.rl.control import PhysicsError

from hdca_mj import rollout_kernels, suite
from hdca_mj.agent import HDCAAgent
from hdca_mj.agent.domain import Domain, DomainError
from hdca_mj.agent.learning import coefficients_for, per_set_counts, redundant_count
from hdca_mj.outputs.schemas import RUN_SCHEMA, start_label  # noqa: F401  (public here)
from hdca_mj.suite.task import per_courier

# The run record's format: its name and version (docs: the run record's fields).
# The run record's format, "hdca-run/2": its fields are `hdca_mj.outputs.schemas.RunRecord`
# (`hdca schema run`). A start is named by `start_label` there ("I12", "13.7,6.4").
RECORD_SCHEMA = RUN_SCHEMA
DEFAULT_TIME_LIMIT = suite.courier.DEFAULT_TIME_LIMIT  # s; a run not finished by then is a timeout
# A courier in contact with the office for this many control ticks in a row is pinned: its run
# ends there, failed (2 s at 10 Hz; a recovering courier backs off within a few ticks).
PINNED_CONTACT_TICKS = 20


@dataclasses.dataclass
class RunResult:
    record: dict
    trace: dict


def start_yaw(seed: int) -> float:
    """The starting heading of a seed: 0 for seed 0, else a heading drawn from the seed."""
    if seed == 0:
        return 0.0
    return float(np.random.default_rng(seed).uniform(-np.pi, np.pi))


def start_value(start: Any) -> Any:
    """A start as given on the command line or in a file: a name, or an (x, y) pair."""
    if isinstance(start, str) and "," in start:
        try:
            return tuple(float(v) for v in start.split(","))
        except ValueError:
            raise ValueError(f"start {start!r}: valid choices are an intersection name of "
                             "the world or 'x,y' in metres") from None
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
             domain: Domain | None = None, world: Any = None, events=None,
             team_errands: bool = False):
    """The errands environment for agent rollouts (the agent decides when it is done), in
    `world` (a name or path of a world manifest or MJCF; None: the paper's office), with
    world `events` (`hdca_mj.suite.events`; none by default).

    `control_timestep` must equal the agent's cognitive step (domain `cognition.dt`); by
    default it is the domain's (with `domain`) or the suite's (the same 0.1 s). With `domain`,
    another control step is a ValueError. `events`: world events (`hdca_mj.suite.events`),
    none by default. `team_errands`: the errands are the team's (several couriers; each
    errand served once: `hdca_mj.suite.task.Errands`)."""
    if control_timestep is None:
        control_timestep = (domain.param("cognition", "dt") if domain is not None
                            else suite.courier.DEFAULT_CONTROL_TIMESTEP)
    per = per_courier(start, n_robots)
    env = suite.load("courier", "errands",
                      task_kwargs={"start": (start_value(start) if per is None
                                             else [start_value(v) for v in per]),
                                   "n_robots": n_robots,
                                   "time_limit": time_limit, "start_yaw": start_yaw,
                                   "control_timestep": control_timestep,
                                   "terminate_when_done": False, "world": world,
                                   **({"events": list(events)} if events else {}),
                                   **({"team_errands": True} if team_errands else {})})
    if domain is not None:
        check_control_step(env, domain)
    return env


def world_physics(world: Any = None):
    """One environment's physics of `world` (built once per process and world file) to
    check starts and domains against."""
    from hdca_mj.suite.world import manifest_path
    return _world(str(manifest_path(world)))


@functools.lru_cache(maxsize=4)
def _world(manifest: str):
    from hdca_mj.suite.world import load_world
    return make_env(load_world(manifest).default_start, world=manifest).physics


def check_start(start: Any, world: Any = None) -> Any:
    """`start` (a name or an (x, y) point) if it is an intersection or a point in free
    hallway space of `world`; a ValueError naming the valid choices otherwise."""
    from hdca_mj.suite import courier
    return courier.check_start(start_value(start), world_physics(world))


# Hallway segments are sampled this often along their length to check that they run through
# free floor (m): a tenth of the office's 2 m hallway width.
SEGMENT_SAMPLE_STEP = 0.2


def check_world_geometry(m: Mapping) -> None:
    """What a world file means, checked against its MJCF's static boxes: every intersection
    and every target's approach point is free floor where the courier's footprint fits, and
    every hallway segment runs through free floor (sampled every SEGMENT_SAMPLE_STEP m) past
    the blocks (boxes at least half a hallway wide both ways; the smaller obstacles a courier
    steers around are allowed on a segment). DomainError, one line, otherwise."""
    name, r = m.get("name", ""), float(m["footprint_radius"])
    inter = m["intersections"]
    boxes = [(np.array(o["center"], dtype=float), np.array(o["half_size"], dtype=float))
             for o in m.get("obstacles", ())]

    def clearance(points, min_half=0.0):
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        best = np.full(len(pts), np.inf)
        for c, h in boxes:
            if min(h) < min_half:
                continue
            d = np.maximum(np.abs(pts - c) - h, 0.0)
            best = np.minimum(best, np.hypot(d[:, 0], d[:, 1]))
        return best - r

    for k, xy in inter.items():
        c = clearance([xy])[0]
        if c < 0:
            raise DomainError(f"world {name!r}: intersections.{k}: {list(xy)!r} is not free "
                              f"floor (the courier's footprint, radius {r:.2f} m, overlaps a "
                              f"static box by {-c:.2f} m); valid: a point in a hallway")
    for target, spec in m["targets"].items():
        c = clearance([spec["approach"]])[0]
        if c < 0:
            raise DomainError(f"world {name!r}: targets.{target}.approach: "
                              f"{list(spec['approach'])!r} is not free floor (the courier's "
                              f"footprint overlaps a static box by {-c:.2f} m); valid: a point "
                              "in the hallway beside the target")
    min_half = 0.25 * float(m.get("hallway_width", 2.0))
    for a, b in m["hallways"]:
        pa, pb = np.array(inter[a], dtype=float), np.array(inter[b], dtype=float)
        n = max(2, int(math.ceil(math.dist(pa, pb) / SEGMENT_SAMPLE_STEP)) + 1)
        pts = pa + np.linspace(0.0, 1.0, n)[:, None] * (pb - pa)
        c = clearance(pts, min_half)
        worst = int(np.argmin(c))
        if c[worst] < 0:
            raise DomainError(f"world {name!r}: hallways.segments: [{a!r}, {b!r}] runs into a "
                              f"block at ({pts[worst][0]:.2f}, {pts[worst][1]:.2f}) (by "
                              f"{-c[worst]:.2f} m for the courier's footprint); valid: "
                              "segments along hallways, between neighbouring intersections")


def check_domain_world(domain: Domain, world_map: Mapping | None = None,
                       world: Any = None, geometry: bool = True) -> None:
    """The domain against the world: every task's target is a target of the world, every
    errand of the world is served by some task's target (else every run fails "errands not
    done"), every target's approach point (where the navigator brings a courier) is within
    the service radius of its site, and the world's couriers' wheels reach the cruise speed
    (speed <= wheel_speed_limit * wheel_radius). DomainError otherwise, one line."""
    from hdca_mj.suite.task import DEFAULT_SERVICE_RADIUS
    m = world_map or world_physics(world).world_map()
    targets = list(m["targets"])
    name = m.get("name", "")
    for task, target in zip(domain.tasks, domain.targets):
        if target not in targets:
            raise DomainError(f"tasks.{task}.target: {target!r} is not a target of the world "
                              f"{name!r}; valid choices are {', '.join(targets)}")
    served = {m["targets"][t]["errand"] for t in domain.targets}
    for errand in m.get("errands", ()):
        if errand not in served:
            at = [t for t, spec in m["targets"].items() if spec["errand"] == errand]
            raise DomainError(f"tasks: no task serves the world {name!r}'s errand {errand!r} "
                              f"(its targets: {', '.join(at)}); every run would fail with "
                              "errands not done: add a task whose target is one of them")
    if geometry:              # once per command, not per agent (make_agent skips it)
        check_world_geometry(m)
    for target, spec in m["targets"].items():
        d = math.dist(spec["site"], spec["approach"])
        if d > DEFAULT_SERVICE_RADIUS:
            raise DomainError(f"world {name!r}: targets.{target}.approach: "
                              f"{list(spec['approach'])!r} is {d:.2f} m from the target's site "
                              f"{list(spec['site'])!r}; valid: within the service radius "
                              f"{DEFAULT_SERVICE_RADIUS:g} m")
    speed = domain.param("navigation", "speed")
    top = m["wheel_speed_limit"] * m["wheel_radius"]
    if speed > top:
        raise DomainError(f"navigation.speed: {speed:g} m/s: the couriers' wheels reach at "
                          f"most {top:g} m/s ({m['wheel_speed_limit']:g} rad/s x "
                          f"{m['wheel_radius']:g} m); valid range is 0 < speed <= {top:g}")


# Contacts are looked up (`Physics.wall_contacts`, a scan of MuJoCo's contact list) only on
# ticks where some courier's footprint clearance is below this bound (m). The footprint circle
# (`footprint_radius`) holds every collision geom of the courier in the floor plane, and the
# clearance is its distance in the floor plane to the nearest static box, from the same state
# the step's collision detection ran on (`Physics.step` ends with mj_step1): the distance in
# space between any courier geom and any static box is at least that. MuJoCo makes a contact
# only between geoms nearer than their margin (0 in the office; `Physics.contact_margin`), so
# none is possible while the clearance exceeds the margin. The 2 cm added to it cover how far
# the collision geoms (all within 0.15 m of the floor) move out of the footprint when the
# courier tilts: under 1 mm at the 3 mrad of an errand run, 7 mm at the 43 mrad of a courier
# driven into walls at full wheel speed; tests/test_recovery.py checks that such runs give
# the same contacts as a look-up at every tick.
CONTACT_CHECK_MARGIN = 0.02


_is_finished = operator.attrgetter("finished")
_NO_STATE = ((np.zeros(0), np.zeros(0)),)   # `all_finite`'s states without a cognitive agent


def rollout(env, agents: Sequence[Any], on_step: Callable | None = None) -> dict:
    """Runs `agents` (one per courier, in courier order) until all finish, time runs out, or
    a courier is pinned (in contact with the office for PINNED_CONTACT_TICKS control ticks in a row).

    Args:
      env: an office errands environment with len(agents) couriers.
      agents: objects with `step(observation) -> (3,) action` and a `finished` flag.
      on_step: called as on_step(env, timestep, agents) after reset and after every step.

    Returns a dict with `timeout` (bool), `pinned` (n,) bool, `min_clearance_m` (n,) (of the
    courier's footprint), `wall_contacts` (n,) (control ticks that ended with a contact between
    any geom of the courier and a static geom), `contact_intervals` (n lists of [t0, t1] s,
    each a run of such ticks), `errands_done` (n, 4) at the end and `failure` (None, or why
    the run was stopped: a non-finite activation, action or pose, or a MuJoCo instability).

    Per tick: the finiteness check and each courier's clearance (from the observation's
    nearest obstacle) are one compiled call each (`rollout_kernels`; NumPy calls on arrays
    of a few numbers cost more than the arithmetic), and contacts are looked up only when a
    courier is near enough to touch (CONTACT_CHECK_MARGIN).

    When every agent says it keeps none of an observation's arrays (`keeps_observation`
    False, as `HDCAAgent` does) and the task can (`Errands.reuse_observation`), the task
    writes each observation into the same arrays during the run, and `on_step` sees them
    rewritten by the next step: what it keeps of `timestep.observation` it copies.
    """
    task = env.task
    reuse = (not getattr(task, "reusing_observation", True)
             and all(getattr(a, "keeps_observation", True) is False for a in agents)
             and task.reuse_observation(True))
    try:
        return _rollout(env, agents, on_step)
    finally:
        if reuse:
            task.reuse_observation(False)


def _rollout(env, agents: Sequence[Any], on_step: Callable | None) -> dict:
    """`rollout`'s loop."""
    physics = env.physics
    for agent in agents:
        if isinstance(getattr(agent, "domain", None), Domain):
            check_control_step(env, agent.domain)
    footprint = physics.world_map()["footprint_radius"]
    check_below = physics.contact_margin() + CONTACT_CHECK_MARGIN
    timestep = env.reset()
    n = len(agents)
    ks = range(n)
    cognitive = [a for a in agents if getattr(a, "state", None) is not None]
    one = cognitive[0] if len(cognitive) == 1 else None
    # The nearest obstacle point is in the observation: clearance = distance - footprint
    # (the checks compiled: `rollout_kernels`, their plain forms there).
    min_clearance = np.full(n, math.inf)
    rollout_kernels.clearances(timestep.observation["obstacle_offset"], footprint,
                               min_clearance, check_below)
    contacts = [0] * n
    in_contact = [0] * n                       # ticks in a row
    intervals: list[list[list[float]]] = [[] for _ in ks]
    together = n > 1          # several couriers: their contacts with each other, counted apart
    between = [0] * n
    between_in_contact = [0] * n
    between_intervals: list[list[list[float]]] = [[] for _ in ks]
    min_gap = [math.inf] * n   # least distance between this courier's footprint and another's
    action = np.zeros(3 * n)
    failure = None
    book = getattr(env.task, "requests", None)     # requests over time (None: none)
    if on_step:
        on_step(env, timestep, agents)
    while True:
        obs = timestep.observation
        for k, agent in enumerate(agents):
            action[3 * k:3 * k + 3] = agent.step(obs)
        # (one sum: of bounded values it is finite exactly when every one of them is)
        if one is not None:             # one cognitive agent: its arrays as arguments
            finite = rollout_kernels.all_finite_one(action, obs["pose"], one.state.intentions,
                                                    one.state.desires)
        else:
            states = ()
            for a in cognitive:
                states += ((a.state.intentions, a.state.desires),)
            finite = rollout_kernels.all_finite(action, obs["pose"], states or _NO_STATE)
        if not finite:
            failure = (f"non-finite activation, action or pose at t = "
                       f"{float(obs['time'][0]):.2f} s")
            break
        if all(map(_is_finished, agents)) and (book is None or not book.pending()):
            break
        try:
            timestep = env.step(action)
        except PhysicsError as e:
            failure = f"physics: {str(e).splitlines()[0] if str(e) else type(e).__name__}"
            break
        # (as np.minimum: a NaN clearance, of a pose gone non-finite, is kept, and looked at)
        near = rollout_kernels.clearances(timestep.observation["obstacle_offset"], footprint,
                                          min_clearance, check_below)
        if near or any(in_contact):
            touching = physics.wall_contacts().tolist()
            now = float(timestep.observation["time"][0])
            for k in ks:
                if touching[k]:
                    if in_contact[k] == 0:
                        intervals[k].append([now, now])
                    intervals[k][-1][1] = now
                    contacts[k] += 1
                    in_contact[k] += 1
                else:
                    in_contact[k] = 0
        if together:
            _couriers_touching(physics, timestep, footprint, check_below, min_gap, between,
                               between_in_contact, between_intervals)
        if on_step:
            on_step(env, timestep, agents)
        if timestep.last() or max(in_contact) >= PINNED_CONTACT_TICKS or (
                together and max(between_in_contact) >= PINNED_CONTACT_TICKS):
            break
    pinned = np.array(in_contact) >= PINNED_CONTACT_TICKS
    if together:
        pinned |= np.array(between_in_contact) >= PINNED_CONTACT_TICKS
    requests = None
    if book is not None:
        from hdca_mj import request_records
        requests = request_records.table(book, [getattr(a, "agent", a) for a in agents],
                                         float(timestep.observation["time"][0]))
    return {"timeout": failure is None and not pinned.any() and (
                not all(a.finished for a in agents) or bool(book and book.pending())),
            **({} if requests is None else {"requests": requests}),
            "pinned": pinned,
            "min_clearance_m": min_clearance, "wall_contacts": np.array(contacts),
            "contact_intervals": intervals,
            "errands_done": timestep.observation["errands_done"].copy(), "failure": failure,
            "world": env.physics.world.name,
            # (a start's point: the centre of the intersection it names)
            "intersections": {k: [float(v[0]), float(v[1])]
                              for k, v in physics.world.intersections.items()},
            **({} if not together else {
                "courier_contacts": np.array(between), "min_courier_gap_m": np.array(min_gap),
                "courier_contact_intervals": between_intervals})}


def _couriers_touching(physics, timestep, footprint, check_below, min_gap, between,
                       in_contact, intervals) -> None:
    """One tick of the couriers' contacts with each other (in place): the least gap between
    footprints, and the contacts, looked up only when two footprints are within
    `check_below` of each other."""
    poses = timestep.observation["pose"].tolist()
    near = False
    for k, (x, y, _) in enumerate(poses):
        for j, (xj, yj, _) in enumerate(poses):
            if j != k:
                gap = math.hypot(xj - x, yj - y) - 2.0 * footprint
                if gap < min_gap[k]:
                    min_gap[k] = gap
                near = near or gap < check_below
    if not (near or any(in_contact)):
        return
    touching = physics.courier_contacts().tolist()
    now = float(timestep.observation["time"][0])
    for k in range(len(poses)):
        if touching[k]:
            if in_contact[k] == 0:
                intervals[k].append([now, now])
            intervals[k][-1][1] = now
            between[k] += 1
            in_contact[k] += 1
        else:
            in_contact[k] = 0


def redundancy_text(record: Mapping) -> str:
    """A run's redundant tasks per set, by the sets' names: "pens 1", "supplies 1, coffee 2"
    (records without `redundant_by_set`: "redundant tasks N")."""
    by_set = record.get("redundant_by_set")
    if by_set:
        return ", ".join(f"{name} {n}" for name, n in by_set.items())
    return f"redundant tasks {record.get('redundant_count', record.get('pen_tasks'))}"


def run_record(agent: HDCAAgent, start: Any, outcome: Mapping, k: int = 0) -> dict:
    """The JSON-able record of one agent's run."""
    tasks = agent.tasks_record()
    done_errands = bool(np.all(outcome["errands_done"][k] > 0.5))
    contact_steps = int(outcome["wall_contacts"][k])
    failure = outcome.get("failure")
    done = outcome["errands_done"][k]
    status, reason = run_status(agent.finished, done_errands, contact_steps,
                                bool(outcome["pinned"][k]), failure,
                                (int(np.sum(done > 0.5)), int(np.size(done))))
    start = start_value(start)
    clearance = float(outcome["min_clearance_m"][k])
    record = {
        # What the record is (its format, the world and domain it ran in): RECORD_SCHEMA.
        "schema": RECORD_SCHEMA,
        "world": outcome.get("world"),
        "domain": agent.domain.name,
        "agent": agent.kind.name,
        "start": start_label(start),
        "start_xy": (list(outcome["intersections"][start]) if isinstance(start, str)
                     else [float(start[0]), float(start[1])]),
        "status": status,
        "reason": reason,
        "completion_time_s": None if agent.finish_time is None else round(agent.finish_time, 6),
        "tasks": tasks,
        "sequence": [t["name"] for t in tasks],
        "redundant_count": redundant_count([t["name"] for t in tasks], agent.domain),
        "redundant_tasks": per_set_counts([t["name"] for t in tasks], agent.domain),
        "redundant_by_set": dict(zip(agent.domain.redundancy_set_names,
                                     per_set_counts([t["name"] for t in tasks], agent.domain))),
        # Deprecated alias of redundant_count (the office's pen tasks), kept for scripts
        # that read it; CHANGELOG.md.
        "pen_tasks": redundant_count([t["name"] for t in tasks], agent.domain),
        "errands_done": bool(done_errands),
        "transitions": [t.to_dict() for t in agent.transitions],
        "deliberations": sum(t.deliberated for t in agent.transitions),
        "min_clearance_m": round(clearance, 4) if math.isfinite(clearance) else None,
        "wall_contact_steps": contact_steps,
        "braking_ticks": agent.navigator.braking_ticks,
        "contact_intervals_s": [[round(a, 6), round(b, 6)]
                                for a, b in outcome["contact_intervals"][k]],
    }
    if "courier_contacts" in outcome:          # several couriers shared the world
        gap = float(outcome["min_courier_gap_m"][k])
        rules = getattr(agent, "traffic", None)
        dt = agent.dt
        record.update({
            "courier_contact_steps": int(outcome["courier_contacts"][k]),
            "courier_contact_intervals_s": [[round(a, 6), round(b, 6)] for a, b in
                                            outcome["courier_contact_intervals"][k]],
            "min_courier_gap_m": round(gap, 4) if math.isfinite(gap) else None,
            "waited_s": 0.0 if rules is None else round(rules.waited_ticks * dt, 6),
            "yielded_s": 0.0 if rules is None else round(rules.yield_ticks * dt, 6),
            "detours": 0 if rules is None else rules.detours})
        if record["status"] == "completed" and record["courier_contact_steps"]:
            record["status"] = "failed"
            record["reason"] = (f"touched another courier on "
                                f"{record['courier_contact_steps']} control ticks")
    if "requests" in outcome:                 # requests over time (hdca_mj.request_records)
        from hdca_mj import request_records
        record["requests"] = outcome["requests"]
        record["request_perceptions"] = ([] if agent.requests is None
                                         else agent.requests.record())
        request_records.status(record, outcome["requests"])
    if getattr(agent, "perception", None) is not None:       # a world with events
        record["perceived"] = agent.perception.record()
        record["interruptions"] = sum(t.cause not in ("start", "completed", "dropped",
                                                      "overtaken")
                                      for t in agent.transitions)
    return record


def run_status(finished: bool, errands_done: bool, contact_steps: int, pinned: bool,
               failure: str | None = None,
               progress: tuple[int, int] | None = None) -> tuple[str, str | None]:
    """(status, reason): `completed` (every errand done, the agent finished, no contact),
    `failed` (stopped by `failure`, pinned against the office, any contact, or finished with
    errands left), or `timeout` (still going at the time limit; `progress`, (errands done,
    errands), says how far it got)."""
    if failure:
        return "failed", failure
    if pinned:
        return "failed", (f"pinned: in contact with the office for {PINNED_CONTACT_TICKS} "
                          "control ticks in a row")
    if not finished:
        how_far = f" ({progress[0]} of {progress[1]} errands done)" if progress else ""
        return "timeout", f"not finished at the time limit{how_far}"
    if contact_steps:
        return "failed", f"touched the office on {contact_steps} control ticks"
    if not errands_done:
        return "failed", "finished with errands not done"
    return "completed", None


def make_agent(domain: Domain, kind_name: str, world_map: Mapping,
               learned: Mapping | None = None, courier: int = 0,
               hebbian_c1: float | None = None, coefficients=None,
               graded_learning: bool = False) -> HDCAAgent:
    kind = domain.agent(kind_name)
    check_domain_world(domain, world_map, geometry=False)
    if coefficients is None:
        coefficients = coefficients_for(domain, kind, learned)
    return HDCAAgent(domain, kind, world_map, coefficients, courier=courier,
                     hebbian_c1=hebbian_c1, graded_learning=graded_learning)


def start_xy(start: Any, world: Any = None) -> tuple[float, float]:
    """A start's point (m): an intersection's centre in `world`, or the point itself."""
    start = start_value(start)
    if isinstance(start, str):
        x, y = world_physics(world).world_map()["intersections"][start]
        return float(x), float(y)
    return float(start[0]), float(start[1])


def noisy_env(start: Any, start_yaw: float, noise, seed: int, run: int | None = None,
              time_limit: float = DEFAULT_TIME_LIMIT, control_timestep: float | None = None,
              world: Any = None, events=None):
    """One realization's environment of a run from `start` at `start_yaw` with `noise`
    (`hdca_mj.noise.Noise`; `seed`: the heading seed, `run`: a training run's number): the
    courier placed at the jittered start. Returns (env, sensor Generator, wheel Generator)."""
    from hdca_mj import noise as noise_module
    at, sensors, wheels = noise.generators(start_value(start), seed, run)
    xy, yaw = noise_module.start_placement(start_xy(start, world), start_yaw, at,
                                           noise.parameters)
    env = make_env(xy, 1, time_limit, start_yaw=yaw, control_timestep=control_timestep,
                   world=world, events=events)
    return env, sensors, wheels


def run_errands(domain: Domain, kind_name: str, start: Any, learned: Mapping | None = None,
                time_limit: float = DEFAULT_TIME_LIMIT, hebbian_c1: float | None = None,
                coefficients=None, env=None, world: Any = None,
                events=None, graded_learning: bool = False, noise=None,
                start_yaw: float = 0.0, seed: int = 0,
                run: int | None = None) -> tuple[RunResult, HDCAAgent]:
    """One agent's errand run from `start` in `world`. Returns the result and the agent
    (whose coefficients, after a run with `hebbian_c1`, carry what Hebbian learning
    changed). `events`: world events of the environment made here (with `env`: that
    one's).

    `noise` (`hdca_mj.noise.Noise`; None: none, the deterministic run): one realization of
    the run from `start` at `start_yaw`, its draws seeded by (realization, `seed`, start,
    `run`); the environment is made here (with the jittered start), so not with `env`."""
    dt = domain.param("cognition", "dt")
    sensors = wheels = None
    if noise is not None:
        if env is not None:
            raise ValueError("run_errands: a run with noise makes its own environment "
                             "(its start is jittered): pass start_yaw, not env")
        env, sensors, wheels = noisy_env(start, start_yaw, noise, seed, run, time_limit, dt,
                                         world, events)
    env = env or make_env(start, 1, time_limit, start_yaw=start_yaw,
                          control_timestep=dt, world=world,
                          events=events)
    agent = make_agent(domain, kind_name, env.physics.world_map(), learned,
                       hebbian_c1=hebbian_c1, coefficients=coefficients,
                       graded_learning=graded_learning)
    if noise is None:
        outcome = rollout(env, [agent])
    else:
        from hdca_mj import noise as noise_module
        outcome = rollout(env, [noise_module.wrap(agent, noise, sensors, wheels)])
    return RunResult(run_record(agent, start, outcome), agent.trace()), agent


def run_together(domain: Domain, kind_names: Sequence[str], start: Any,
                 learned: Mapping | None = None, time_limit: float = DEFAULT_TIME_LIMIT,
                 on_step: Callable | None = None, start_yaw: Any = 0.0,
                 world: Any = None, events=None, noise=None,
                 seed: int = 0) -> list[RunResult]:
    """Several agents as couriers of one scene: they see, avoid and wait for each other
    (`hdca_mj.agent.traffic`, `hdca_mj.suite.traffic`).

    `start`: one start for all (the couriers are placed apart near it: the task's
    `start_points`, in each record's `placed_at`) or a list of one per courier; `start_yaw`
    one heading or a list of one per courier. `learned`: one learned-coefficients dict for
    every agent, or a list of them (or None), one per agent.

    `noise` (`hdca_mj.noise.Noise`; None: none, the deterministic scene): one realization
    of the scene, each courier with its own Generators (`Noise.generators` of its start and
    its index, with the heading seed `seed`): its start point and heading jittered from
    where the deterministic scene places it (`placed_at` is the jittered point), its
    sensors and wheels perturbed (`hdca_mj.noise.NoisyAgent`). Records keep the starts as
    named."""
    n, dt = len(kind_names), domain.param("cognition", "dt")
    named, draws = start, None
    if noise is not None:
        start, start_yaw, draws = _noisy_starts(start, start_yaw, n, noise, seed,
                                                time_limit, dt, world, events)
    env = make_env(start, n, time_limit, start_yaw=start_yaw, control_timestep=dt,
                   world=world, events=events)
    start = named
    world_map = env.physics.world_map()
    per_agent = (list(learned) if isinstance(learned, (list, tuple))
                 else [learned] * len(kind_names))
    agents = [make_agent(domain, name, world_map, per_agent[k], courier=k)
              for k, name in enumerate(kind_names)]
    driven = agents
    if draws is not None:
        from hdca_mj import noise as noise_module
        driven = [noise_module.wrap(a, noise, *draws[k]) for k, a in enumerate(agents)]
    outcome = rollout(env, driven, on_step)
    if start is None:                        # the world's default start
        start = env.physics.world.default_start
    per = per_courier(start, len(agents))
    results = []
    for k, a in enumerate(agents):
        record = run_record(a, start if per is None else per[k], outcome, k)
        if len(agents) > 1:
            record["placed_at"] = [round(float(v), 6) for v in env.task.start_points[k]]
        results.append(RunResult(record, a.trace()))
    return results


def _noisy_starts(start: Any, start_yaw: Any, n: int, noise, seed: int, time_limit: float,
                  dt: float, world: Any, events) -> tuple[Any, Any, list]:
    """`run_together`'s realization: each courier's jittered start point and heading (from
    where the deterministic scene places it) and its (sensor, wheel) Generators, all from
    `noise.generators(its start, seed, courier=k)`."""
    from hdca_mj import noise as noise_module
    placed = make_env(start, n, time_limit, start_yaw=start_yaw, control_timestep=dt,
                      world=world, events=events)
    placed.reset()
    task = placed.task
    if start is None:                        # the world's default start
        start = placed.physics.world.default_start
    per = per_courier(start, n)
    points, yaws, draws = [], [], []
    for k in range(n):
        at, sensors, wheels = noise.generators(start_value(start if per is None else per[k]),
                                               seed, courier=k)
        xy, yaw = noise_module.start_placement(task.start_points[k], task.start_headings[k],
                                               at, noise.parameters)
        points.append(xy)
        yaws.append(yaw)
        draws.append((sensors, wheels))
    if n == 1:
        return points[0], yaws[0], draws
    return points, yaws, draws
