"""The courier domain: up to 3 differential-drive couriers running errands in a world of
hallways.

A world is data (hdca_mj/suite/world.py; the format: assets/README.md): its MJCF holds the
geometry (blocks, walls, hallway obstacles, target sites) and its manifest the layout
(intersections, hallway segments, targets with their approach points) and the errand
catalogue (which target serves which errand, what a courier carries at the start and after
a service). The default world is the paper's office (assets/office.xml with
assets/office.world.toml): a 4x4 grid of 2 m hallways around 9 office blocks, 3 hallway
obstacles, 5 targets. SI units throughout (m, rad, s).

Only `Physics` (`physics.py`) knows MJCF names; the `Errands` task (`task.py`) and the agent
see arrays; the sensors' geometry is `sensing.py`. `suite.load("courier", "errands")` loads
it (the old domain name "office" is a deprecated alias).
"""
from __future__ import annotations


from dm_control.rl import control
from dm_control.utils import containers

from hdca_mj.suite import events as world_events
from hdca_mj.suite import world as world_module
from hdca_mj.suite.physics import MAX_ROBOTS, Physics
from hdca_mj.suite.task import (Errands, check_n_robots, check_positive, check_start,
                                parse_events)
from hdca_mj.suite.world import load_world
from hdca_mj.util.schema import is_finite_real

SUITE = containers.TaggedTasks()

# s: an episode not finished by then ends (a timeout); the command line and rollouts use it
DEFAULT_TIME_LIMIT = 150.0
_DEFAULT_TIME_LIMIT = DEFAULT_TIME_LIMIT
# The control step: the HDCA domain's cognitive step `cognition.dt` (tasks/office_errands.toml),
# so that an agent's cognition runs at world time (tests/test_policy.py checks they agree).
DEFAULT_CONTROL_TIMESTEP = 0.1
_TASK_KWARGS = ("start", "n_robots", "start_yaw", "control_timestep", "service_radius",
                "terminate_when_done", "normalized_actions", "world", "events",
                "team_errands")

__all__ = ["DEFAULT_CONTROL_TIMESTEP", "DEFAULT_TIME_LIMIT", "Errands", "MAX_ROBOTS", "Physics", "SUITE",
           "check_start", "errands", "get_model_and_assets", "parse_events"]


def get_model_and_assets(n_robots=MAX_ROBOTS, world=None, events=()):
    """The world's MJCF string with couriers 0..n_robots-1, and its assets dict.

    `world`: a `World`, a shipped world's name, a manifest or MJCF path (None: the office).
    The couriers (bodies with cameras and sites, contact excludes, actuators, sensors, one
    proximity sensor per target) are made from the courier template for n_robots.
    `events` (parsed, `parse_events`): one blocker body per hallway_blocked event is added
    (`events.insert_blockers`).
    """
    n_robots = check_n_robots(n_robots)
    xml = world_module.build_mjcf(load_world(world), n_robots)
    return world_events.insert_blockers(xml, events), {}


def _check_control_timestep(value, physics_timestep):
    message = (f"control_timestep {value!r}: valid range is a whole multiple of the physics "
               f"timestep {physics_timestep:g} s (> 0)")
    if not is_finite_real(value) or value <= 0:
        raise ValueError(message)
    n = value / physics_timestep
    if n < 0.5 or abs(n - round(n)) > 1e-6:
        raise ValueError(message)
    return float(value)


# control.Environment's arguments the task sets itself (physics, task, the time limit and the
# control step; n_sub_steps is the control step in physics steps): environment_kwargs
# cannot give them.
_SET_BY_TASK = {"self", "physics", "task", "time_limit", "control_timestep", "n_sub_steps"}


def _check_environment_kwargs(environment_kwargs):
    """`environment_kwargs` as a dict of control.Environment's own arguments; a key the task
    sets (time_limit, control_timestep: task kwargs) or one Environment does not take is a
    one-line ValueError naming the valid keys."""
    if environment_kwargs is None:
        return {}
    if not isinstance(environment_kwargs, dict):
        raise ValueError(f"environment_kwargs {environment_kwargs!r}: a dict of "
                         "control.Environment's keyword arguments")
    import inspect
    valid = [n for n, p in inspect.signature(control.Environment.__init__).parameters.items()
             if n not in _SET_BY_TASK and p.kind is p.POSITIONAL_OR_KEYWORD]
    for key in environment_kwargs:
        if key in _SET_BY_TASK:
            raise ValueError(f"environment_kwargs {key!r}: set by the task (give "
                             f"{'time_limit or control_timestep' if key != 'n_sub_steps' else 'control_timestep'}"
                             f" in task_kwargs); valid keys are {', '.join(valid)}")
        if key not in valid:
            raise ValueError(f"environment_kwargs {key!r}: valid keys are {', '.join(valid)}")
    return dict(environment_kwargs)


# Not tagged "benchmarking": by default the actions are physical (wheel speeds in rad/s), not
# dm-control's [-1, 1] benchmarking convention; `normalized_actions=True` gives that one.
@SUITE.add()
def errands(time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None,
            **task_kwargs):
    """The errands task: couriers start at `start` and serve the world's targets.

    Task kwargs: world (a shipped world's name, a manifest or MJCF path, or a `World`;
    default the paper's office), start (an intersection name, 'random' or an (x, y) hallway
    point, default the world's `default_start`),
    n_robots (1..3, default 1), start_yaw (rad; default None: drawn from `random` each
    episode), control_timestep (s, default 0.1 = the HDCA domain's cognition.dt, a whole
    multiple of 0.005), service_radius (m, default 1.2), terminate_when_done (default True),
    normalized_actions (default False: wheel speeds; True: (v, omega, service) in [-1, 1]),
    events (default none: a list of world events, see `hdca_mj.suite.events`),
    team_errands (default False; with several couriers, True: each errand is served once,
    for the team: `Errands`).
    `random`: a seed or `np.random.RandomState` for the random start heading and point.
    """
    unknown = sorted(set(task_kwargs) - set(_TASK_KWARGS))
    if unknown:
        raise ValueError(f"task kwarg {unknown[0]!r}: valid choices are "
                         f"{', '.join(_TASK_KWARGS + ('time_limit', 'random'))}")
    environment_kwargs = _check_environment_kwargs(environment_kwargs)
    time_limit = check_positive("time_limit", time_limit)
    n_robots = check_n_robots(task_kwargs.pop("n_robots", 1))
    world = load_world(task_kwargs.pop("world", None))
    events = parse_events(task_kwargs.pop("events", None), world=world)
    try:
        physics = Physics.from_xml_string(*get_model_and_assets(n_robots, world, events))
    except ValueError as e:
        if isinstance(e, world_module.WorldError):
            raise
        raise world_module.compile_error(world, e) from None
    control_timestep = _check_control_timestep(
        task_kwargs.pop("control_timestep", DEFAULT_CONTROL_TIMESTEP),
        float(physics.model.opt.timestep))
    if task_kwargs.get("start") is None:
        task_kwargs["start"] = world.default_start
    if events:
        task_kwargs["events"] = events
    task = Errands(physics=physics, random=random, **task_kwargs)
    return control.Environment(physics, task, time_limit=time_limit,
                               control_timestep=control_timestep, **environment_kwargs)

