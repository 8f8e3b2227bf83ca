"""The errands task: what a courier observes, how its actions drive the wheels, service at
targets, reward and termination (dm-control's `base.Task`).

The task knows the world through `Physics` accessors (`hdca_mj.suite.physics`) and the
sensors' geometry (`hdca_mj.suite.sensing`); it knows nothing of BDI. The observation and
action layout is documented in `Errands`' docstring.
"""
from __future__ import annotations

import collections
import math
import numbers

import numpy as np
from dm_control.suite import base
from dm_env import specs

from hdca_mj.suite import events as world_events
from hdca_mj.suite import kernels
from hdca_mj.suite import requests as world_requests
from hdca_mj.suite import sensing
from hdca_mj.suite import traffic
from hdca_mj.suite.physics import MAX_ROBOTS, quat_yaw
from hdca_mj.suite.world import load_world
from hdca_mj.util.schema import is_finite_real

_K_NEAREST = 6         # obstacle_offset: the 6 nearest static boxes
_FLOAT64 = np.dtype(np.float64)   # (the native float64 dtype, one object: compared by `is`)
# The courier centre within this distance of a target site can be serviced there (> the 1.0 m
# from an approach point to its site).
_DEFAULT_SERVICE_RADIUS = 1.2
DEFAULT_SERVICE_RADIUS = _DEFAULT_SERVICE_RADIUS   # m: a service reaches a target this near
# A random start (start="random") keeps at least this clearance from every static box, m.
_RANDOM_START_CLEARANCE = 0.1


def parse_events(events, source="events", world=None):
    """World events (`hdca_mj.suite.events`) validated against the world's map (default:
    the office): its intersections, hallway segments and targets."""
    w = load_world(world)
    names = list(w.intersections)
    hallways = {frozenset((names[a], names[b])) for a, b in w.hallways}
    return world_events.parse(events, w.intersections, w.pitch, w.hallway_width, w.targets,
                              source, hallways)


# ---------------------------------------------------------------------------------------------
# Validation: every bad value is a ValueError with a one-line message naming the valid range.
def check_n_robots(n_robots):
    if (not isinstance(n_robots, numbers.Integral) or isinstance(n_robots, bool)
            or not 1 <= n_robots <= MAX_ROBOTS):
        raise ValueError(f"n_robots {n_robots!r}: valid choices are 1, 2, 3")
    return int(n_robots)


def check_positive(name, value):
    if not is_finite_real(value) or value <= 0:
        raise ValueError(f"{name} {value!r}: valid range is a finite number > 0")
    return float(value)


def per_courier(value, n):
    """`value` as a list of n per-courier values if it is one (a list or tuple of n starts,
    each a name or a point, or of n headings), else None."""
    if n < 2 or not isinstance(value, (list, tuple)) or len(value) != n:
        return None
    if all(isinstance(v, (str, list, tuple)) for v in value):
        return list(value)
    return None


def check_start(start, physics):
    """An (x, y) start point: an intersection name of the world, or a point in free hallway
    space."""
    w = physics.world
    message = (f"start {start!r}: valid choices are {w.start_names()}, 'random' or an (x, y) "
               f"point in a hallway of the {w.name}")
    if isinstance(start, str) and start == "random":
        return None
    if isinstance(start, str):
        if start not in w.intersections:
            raise ValueError(message)
        return w.intersections[start]
    try:
        point = tuple(start)
    except TypeError:
        raise ValueError(message) from None
    if len(point) != 2 or not all(is_finite_real(v) for v in point):
        raise ValueError(message)
    x, y = float(point[0]), float(point[1])
    problem = start_problem(x, y, physics)
    if problem:
        raise ValueError(f"start {start!r}: {problem}; valid choices are {w.start_names()}, "
                         f"'random' or an (x, y) point in a hallway of the {w.name}")
    return x, y


def start_problem(x: float, y: float, physics) -> str | None:
    """Why the point (x, y) cannot be a courier's start (None: it can): outside the world's
    interior, inside a block or wall, or nearer a wall than the courier's footprint radius
    (the distance and the clearance needed, so that a refused start says how far off it is)."""
    w = physics.world
    (xlo, ylo), (xhi, yhi) = w.interior
    if not (xlo < x < xhi and ylo < y < yhi):
        return (f"not in a hallway (outside the {w.name}'s interior "
                f"[[{xlo:g}, {ylo:g}], [{xhi:g}, {yhi:g}]])")
    clearance = float(physics.clearance_at([[x, y]])[0])
    if clearance >= 0.0:
        return None
    radius = float(physics.footprint_radius)
    distance = clearance + radius
    if distance <= 1e-9:
        return "not in a hallway (inside a block or a wall)"
    return (f"too close to a wall: {distance:.3f} m from the nearest wall or block, and the "
            f"courier's footprint needs {radius:.3f} m (its radius) of clearance")


# ---------------------------------------------------------------------------------------------
# Not tagged "benchmarking": by default the actions are physical (wheel speeds in rad/s), not


def observation_values(physics, k_nearest=6, extra=None):
    """The observation as one flat list of floats: per courier k, 7 + 2T + 2K +
    len(extra[k]) values [x, y, yaw, left and right wheel speed, the T target offsets
    (x, y), the K
    obstacle offsets (x, y), the free distance ahead and behind, *extra[k]], then the
    time. Offsets in the courier frame;
    K <= the number of static boxes; `extra` (optional) holds a list per courier.

    This runs every control step. Each NumPy call on these tiny arrays costs one to two
    microseconds (more right after mj_step has filled the caches), which made NumPy the
    largest cost of a control step; with n <= 3 couriers and 16 boxes, scalar Python and
    one array built by the caller is cheaper (see `sensing.Boxes.nearest_offsets`).
    """
    q, sensed, starts = physics.state_lists()
    boxes = physics.boxes
    cos, sin = math.cos, math.sin
    values = []
    for k, a in enumerate(starts):
        x, y = q[a], q[a + 1]
        yaw = quat_yaw(*q[a + 3:a + 7])
        values += (x, y, yaw)
        values += physics.sensed_values(k, sensed)     # wheel speeds, target offsets
        c, s = cos(yaw), sin(yaw)
        values += boxes.nearest_offsets(x, y, c, s, k_nearest)
        values += boxes.free_distances(x, y, c, s)
        if extra is not None:
            values += extra[k]
    values.append(physics.step_time())
    return values


class Errands(base.Task):
    """n couriers (1..3) running errands in a world; several see and touch each other.

    Every courier starts at `start` with heading `start_yaw`, at rest, carrying what the
    world's manifest says (`[carrying]`; in the office: one letter). With `start="random"`
    every episode draws one free hallway point (at least 0.1 m of clearance from every block,
    wall and obstacle) from the task's `random`; with `start_yaw=None` (the default) every
    episode draws the heading, uniform in [-pi, pi). Each of the world's T targets holds an
    errand; a courier is *serviced* at a target when its service channel is > 0.5 while its
    centre is within `service_radius` (default 1.2 m) of the target site (checked at the start
    of the control step, on the pose the agent observed). Each target services each courier at
    most once per episode; service away from every target, or a repeated request, does
    nothing. A service marks the target's errand done and changes what the courier carries as
    the manifest's `[errands]` say (set an item to a count, or add to it); several targets may
    serve the same errand.

    The targets (observation order), their sites, approach points and errands, the E errands
    and the C carried items are the world's: `Physics.world_map()` lists them, and the
    office's are documented in assets/office.world.toml (every approach point 1.0 m from its
    site, inside the default service radius of 1.2 m).

    ## Action space

    `BoundedArray` shape (3n,), float64, named "courier0_left,courier0_right,courier0_service,
    ..." (or "courier0_v,courier0_omega,courier0_service,..." with `normalized_actions`). For
    courier k, entries 3k..3k+2:

        | idx  | action                     | min | max | unit  |
        |------|----------------------------|-----|-----|-------|
        | 3k   | left wheel speed command   | -30 | 30  | rad/s |
        | 3k+1 | right wheel speed command  | -30 | 30  | rad/s |
        | 3k+2 | service request (> 0.5)    | 0   | 1   | -     |

    Wheel radius R = 0.06 m and axle track B = 0.30 m: w_L = (v - omega B/2)/R,
    w_R = (v + omega B/2)/R. Positive wheel speeds drive forward. The agent's top command,
    1.0 m/s turning at 4.0 rad/s, needs 26.7 rad/s on the outer wheel: within the limit, and
    tracked within 5% (tests/test_drive.py).

    With `normalized_actions=True` every entry is in [-1, 1] (dm-control's benchmarking
    convention): 3k is the forward speed v / v_max, 3k+1 the turn rate omega / omega_max, 3k+2
    a service request where > 0. v_max = R w_max = 1.8 m/s and omega_max = 2 R w_max / B =
    12 rad/s (w_max = 30 rad/s): w_L = w_max (v_n - omega_n), w_R = w_max (v_n + omega_n), so
    every pair of wheel speeds within the limits is an action of the box; where |v_n| +
    |omega_n| > 1 the motors clamp the outer wheel at w_max (MuJoCo's ctrlrange).

    Values outside the bounds are clipped to them; an action of another shape, or with a value
    that is not a finite number, is a ValueError naming the expected shape.

    ## Observation space

    An OrderedDict of float64 arrays, leading courier axis n; all are views of one array
    made new each step (never of MuJoCo's memory or of an earlier observation; after
    `reuse_observation()`, which the rollout asks for, one array rewritten each step):

        | key             | shape    | content                                              | unit   |
        |-----------------|----------|------------------------------------------------------|--------|
        | pose            | (n, 3)   | x, y, yaw in the world frame (x east, y north)       | m, rad |
        | wheel_speed     | (n, 2)   | left, right wheel joint speed                        | rad/s  |
        | target_offset   | (n, T, 2)| each target site in the courier frame (x fwd, y left)| m      |
        | obstacle_offset | (n, 6, 2)| nearest point of the 6 nearest static boxes (blocks, | m      |
        |                 |          | walls, obstacles), courier frame, nearest first      |        |
        | free_distance   | (n, 2)   | how far the courier's footprint (radius              | m      |
        |                 |          | `footprint_radius`, wheels included) can drive       |        |
        |                 |          | straight ahead, and straight back, before it touches |        |
        |                 |          | a static box; 0 when touching, at most 1.0           |        |
        | serviced        | (n, T)   | 1.0 where serviced at that target (observation order)| -      |
        | errands_done    | (n, E)   | 1.0 per errand done (the manifest's errand order)    | -      |
        | carrying        | (n, C)   | counts of each carried item (the manifest's order)   | -      |
        | time            | (1,)     | simulated time since the episode start, from the     | s      |
        |                 |          | physics step count (no float drift: 33.2, not        |        |
        |                 |          | 33.19999999999853)                                   |        |

    With world events (`events=[...]`, `hdca_mj.suite.events`: a blocked hallway block, a
    closed target, a target's stock) three more entries follow `carrying`: `refused` (n, T:
    why this step's service request at each target was refused, 0 none, 1 closed, 2 empty),
    `blocked_seen` (n, B: the blockers a courier perceives, within sensing range in line of
    sight) and `blocked_offset` (n, B, 2: their centres in the courier frame). A blocker
    standing in the world is a box of `obstacle_offset` and `free_distance`, and touching it
    is a contact. Without events the observation is as above.

    With requests over time (events of type `requests`, `hdca_mj.suite.requests`) three
    more entries follow: `request_seen` (n, T: 1.0 where the courier perceives the target's
    requests now), `request_open` (n, T: the open requests there, where seen) and
    `requests_served` (n, T: how many this courier served there). A service at a target with
    an open request serves the oldest one (one per service), even where the courier's own
    errand there is done.

    With several couriers (n > 1) five more entries follow (`hdca_mj.suite.traffic`, values
    in assets/traffic.toml), each row about the n - 1 others in courier order:
    `courier_seen` (n, n-1: 1.0 within the sensing range), `courier_offset` (n, n-1, 2: the
    other's centre in this courier's frame, m), `courier_heading` (n, n-1: the other's heading
    minus this one's, rad), `courier_velocity` (n, n-1, 2: the other's velocity in this
    courier's frame, m/s) and `target_busy` (n, T: 1.0 where another courier holds the
    target, which then refuses this one's service); `free_distance` counts the other
    couriers' footprints. Couriers collide with each other (contacts counted apart from
    the office's, `Physics.courier_contacts`); several couriers given one start are placed
    apart near it (`start_points`), and `start` and `start_yaw` may be lists, one per
    courier. With one courier none of this exists: the observation is the paper's.

    Team errands (`team_errands=True`, several couriers): the errands are the team's. Each
    errand is served once, by whichever courier serves it first: `errands_done` is the
    team's (every row the same) and a courier asking at a target whose errand another
    courier has served gets no service; it is told so by one more entry, `team_served`
    (n, T: 1.0 where this courier asked at a target whose errand a teammate has served).
    The task lists every service (`served`) and every refused visit (`duplicates`). A
    courier may still serve its own errand twice (the paper's redundant tasks).

    ## Cameras

        | name            | kind                                                              |
        |-----------------|-------------------------------------------------------------------|
        | top             | fixed, orthographic, straight down: the whole world (videos,      |
        |                 | Gymnasium's rgb_array)                                            |
        | courier{k}_track| behind and above courier k, turning with it (looks where it drives)|
        | courier{k}_ego  | courier k's own view: on its mast, looking ahead                  |
        | free (id -1)    | MuJoCo's free camera, framed by the model's <statistic>: the      |
        |                 | office from the south, 55 degrees down (the viewer's start view)     |

    ## Reward

    In [0, 1]: the mean over couriers of the fraction of its E errands done.

    ## Termination

    Discount 0.0 (episode ends) when every courier has done all its errands (and, with
    requests, every request has arrived and been served), only if `terminate_when_done`; otherwise (and always) the episode ends at the time limit with
    discount 1.0.

    ## dm-control's suite checks (tests/test_suite.py runs them)

    Every check of dm_control/suite/suite_test.py holds, with two stated exceptions:
    the action bounds are [-1, 1] only with `normalized_actions=True` (so the task is not
    tagged "benchmarking"); and `serviced`, `errands_done` and `carrying` are constant under
    random actions (they change only when a courier asks for service at a target), so the
    constant-elements check skips them (and, with several couriers, `courier_seen` and
    `target_busy`, constant while the couriers stay in range and ask for no service).
    """

    def __init__(self, physics, start=None, start_yaw=None,
                 service_radius=_DEFAULT_SERVICE_RADIUS,
                 terminate_when_done=True, normalized_actions=False, random=None,
                 events=(), team_errands=False):
        """Checks the settings against the world in `physics` (ValueError when bad)."""
        self._n = physics.n_couriers()
        if not isinstance(team_errands, (bool, np.bool_)):
            raise ValueError(f"team_errands {team_errands!r}: valid choices are True, False")
        # Team errands (several couriers): each errand is served once, for the team.
        self._team = bool(team_errands) and self._n > 1
        if start is None:                                 # the world's default start
            start = physics.world.default_start
        events = parse_events(events, world=physics.world)
        self._events = events
        # Requests over time (hdca_mj.suite.requests): None without any.
        requests = world_requests.requests_of(events)
        events = tuple(e for e in events if not isinstance(e, world_requests.Requests))
        self._requests = (world_requests.Book(requests, list(physics.world.targets),
                                              physics.target_positions(), self._n)
                          if requests else None)
        # World events (hdca_mj.suite.events): None without any, and then nothing of them
        # is computed or observed.
        self._world = (world_events.World(events, list(physics.world.targets)) if events
                       else None)
        if self._world is not None and physics.n_blockers() != len(self._world.blockers):
            raise ValueError(f"events: {len(self._world.blockers)} hallway_blocked events "
                             f"but {physics.n_blockers()} blocker bodies in the model "
                             "(build it with get_model_and_assets(n_robots, world, events))")
        # One start for every courier (several are placed apart near it), or one per courier.
        starts = per_courier(start, self._n)
        self._starts = (None if starts is None
                        else [check_start(v, physics) for v in starts])  # None: random
        self._start = None if starts is not None else check_start(start, physics)
        yaws = per_courier(start_yaw, self._n) if isinstance(start_yaw, (list, tuple)) else None
        if isinstance(start_yaw, (list, tuple)) and yaws is None:
            yaws = (list(start_yaw) if len(start_yaw) == self._n else [float("nan")])
        for yaw in (yaws if yaws is not None else [start_yaw]):
            if yaw is not None and not is_finite_real(yaw):
                raise ValueError(f"start_yaw {start_yaw!r}: valid range is a finite angle in "
                                 f"rad, None (random), or a list of {self._n} of them (one "
                                 "per courier)")
        self._start_yaws = None if yaws is None else [None if v is None else float(v)
                                                      for v in yaws]
        self._start_yaw = (None if start_yaw is None or yaws is not None
                           else float(start_yaw))
        # Several couriers: what they sense of each other, which target serves whom.
        self._traffic = None
        if self._n > 1:
            self._traffic = traffic.Sensing(self._n, physics.footprint_radius,
                                            traffic.parameter("sensing", "courier_range"),
                                            sensing.FREE_DISTANCE_RANGE)
            ticks = int(round(traffic.parameter("service", "release_after_rest")
                              / physics.model.opt.timestep))
            self._holders = (traffic.Holders(len(physics.world.targets), ticks)
                             if traffic.parameter("service", "one_at_a_time") else None)
            self._rest_ticks = [0] * self._n     # physics steps at rest, per courier
        self._last_seen = None                   # the last observation's time (s)
        self._service_radius = check_positive("service_radius", service_radius)
        for name, flag in (("terminate_when_done", terminate_when_done),
                           ("normalized_actions", normalized_actions)):
            if not isinstance(flag, (bool, np.bool_)):
                raise ValueError(f"{name} {flag!r}: valid choices are True, False")
        self._terminate_when_done = bool(terminate_when_done)
        self._normalized = bool(normalized_actions)
        self._wheel_limit = physics.wheel_speed_limit
        self._target_xy = physics.target_positions()
        n = self._n
        if self._normalized:
            self._action_min = np.tile([-1.0, -1.0, -1.0], n)
            self._action_max = np.tile([1.0, 1.0, 1.0], n)
            channels = ("v", "omega", "service")
        else:
            w = physics.wheel_speed_limit
            self._action_min = np.tile([-w, -w, 0.0], n)
            self._action_max = np.tile([w, w, 1.0], n)
            channels = ("left", "right", "service")
        self._action_names = ",".join(f"courier{k}_{a}" for k in range(n) for a in channels)
        self._action_shape = (3 * n,)
        self._lo, self._hi = self._action_min.tolist(), self._action_max.tolist()
        self.start_point = self._start          # this episode's start (x, y)
        self.start_heading = self._start_yaw    # this episode's start heading
        # Errand state: one array (copied into each observation) and views into it.
        w = self._layout = physics.world                 # the world's manifest
        nt, ne, ni = len(w.targets), len(w.errands), len(w.items)
        self._state = np.zeros((n, nt + ne + ni))
        self._serviced, self._errands_done, self._carrying = (
            self._state[:, :nt], self._state[:, nt:nt + ne], self._state[:, nt + ne:])
        # One observation record per courier: Physics.observation_values, then the state.
        self._row_dtype = np.dtype([
            ("pose", np.float64, (3,)),
            ("wheel_speed", np.float64, (2,)),
            ("target_offset", np.float64, (nt, 2)),
            ("obstacle_offset", np.float64, (_K_NEAREST, 2)),
            ("free_distance", np.float64, (2,)),
            ("serviced", np.float64, (nt,)),
            ("errands_done", np.float64, (ne,)),
            ("carrying", np.float64, (ni,)),
        ] + ([] if self._world is None else [
            ("refused", np.float64, (nt,)),
            ("blocked_seen", np.float64, (len(self._world.blockers),)),
            ("blocked_offset", np.float64, (len(self._world.blockers), 2)),
        ]) + ([] if self._requests is None else [
            ("request_seen", np.float64, (nt,)),
            ("request_open", np.float64, (nt,)),
            ("requests_served", np.float64, (nt,)),
        ]) + ([] if self._traffic is None else [
            ("courier_seen", np.float64, (n - 1,)),
            ("courier_offset", np.float64, (n - 1, 2)),
            ("courier_heading", np.float64, (n - 1,)),
            ("courier_velocity", np.float64, (n - 1, 2)),
            ("target_busy", np.float64, (nt,)),
        ]) + ([] if not self._team else [
            ("team_served", np.float64, (nt,)),
        ]))
        self._refused = np.zeros((n, nt))
        self._flat = {}                   # `observation_flat`'s bound arguments, per (K, E)
        self._reuse = False               # `reuse_observation`
        self._kept = None                 # its array and dict of views, once made
        self._reset_errands()
        super().__init__(random=random)

    def _reset_errands(self):
        self._serviced[:] = 0.0
        self._errands_done[:] = 0.0
        self._carrying[:] = self._layout.initial_carrying
        self._reward = 0.0          # cached: errands change only when serviced
        self._all_done = False
        if self._team:
            self._done_by = [-1] * len(self._layout.errands)   # the courier that served it
            self._team_served = [[0.0] * len(self._layout.targets) for _ in range(self._n)]
            self.served = []        # every service: {errand, target, courier, time}
            self.duplicates = []    # every refused visit: {errand, target, courier, time}

    @property
    def n_robots(self):
        return self._n

    def action_spec(self, physics):
        return specs.BoundedArray(shape=self._action_shape, dtype=np.float64,
                                  minimum=self._action_min, maximum=self._action_max,
                                  name=self._action_names)

    def _random_start(self, physics):
        """A free hallway point, uniform over the world's interior (rejection sampling)."""
        lo, hi = self._layout.interior
        while True:
            x, y = self.random.uniform(lo, hi)
            if physics.clearance_at([[x, y]])[0] >= _RANDOM_START_CLEARANCE:
                return float(x), float(y)

    def _random_starts(self, physics, n):
        """n random starts (`_random_start`), at least `[placement] random_separation` m
        apart."""
        apart = traffic.parameter("placement", "random_separation")
        points = []
        while len(points) < n:
            p = self._random_start(physics)
            if all(math.dist(p, q) >= apart for q in points):
                points.append(p)
        return points

    def _episode_starts(self, physics):
        """This episode's start point of every courier."""
        n = self._n
        if self._starts is not None:                  # one per courier
            drawn = iter(self._random_starts(physics, sum(v is None for v in self._starts)))
            return [v if v is not None else next(drawn) for v in self._starts]
        if self._start is None:
            return self._random_starts(physics, n) if n > 1 else [self._random_start(physics)]
        if n == 1:
            return [self._start]
        return traffic.spread_starts(self._start, n, physics.clearance_at,
                                     traffic.parameter("placement", "spacing"),
                                     physics.footprint_radius)

    def initialize_episode(self, physics):
        points = self._episode_starts(physics)
        yaws = []
        for k in range(self._n):
            given = (self._start_yaws[k] if self._start_yaws is not None
                     else self._start_yaw)
            yaws.append(given if given is not None
                        else float(self.random.uniform(-math.pi, math.pi)))
            if self._start_yaws is None and self._start_yaw is None:
                break                                   # one drawn heading for all
        yaws += [yaws[0]] * (self._n - len(yaws))
        (x, y), yaw = points[0], yaws[0]
        self.start_point, self.start_heading = (x, y), yaw
        self.start_points, self.start_headings = [tuple(p) for p in points], yaws
        for k in range(self._n):
            physics.place_courier(k, *points[k], yaws[k], forward=False)
        self._reset_errands()
        if self._traffic is not None and self._holders is not None:
            self._holders.reset()
            self._rest_ticks = [0] * self._n
        self._last_seen = None
        if self._world is not None:
            self._world.reset()
            self._refused[:] = 0.0
            self._world.update_blockers(physics, 0.0)
        if self._requests is not None:
            self._requests.reset()
        super().initialize_episode(physics)

    def _bad_action(self, action):
        return ValueError(f"action {action!r}: expected shape {self._action_shape} of finite "
                          f"numbers ({self._action_names})".replace("\n", " "))

    def before_step(self, action, physics):
        if type(action) is np.ndarray and action.dtype is _FLOAT64:
            array = action          # (the usual case: `getattr` and `asarray` would keep it)
        else:
            action = getattr(action, "continuous_actions", action)
            try:
                array = np.asarray(action, dtype=float)
            except (TypeError, ValueError):
                raise self._bad_action(action) from None
        if array.shape != self._action_shape:
            raise ValueError(f"action shape {array.shape}: expected {self._action_shape} "
                             f"({self._action_names})")
        # Clipped to the action spec, (v, omega) to wheel speeds if normalized, into the
        # actuators: one compiled call (`reference_action` is the same in Python, its test).
        threshold = 0.0 if self._normalized else 0.5
        asked = kernels.apply_action(array, self._action_min, self._action_max,
                                     self._normalized, self._wheel_limit, threshold,
                                     *physics.ctrl_buffers())
        if asked < 0:
            raise self._bad_action(array.tolist())
        if self._world is not None:
            self._refused[:] = 0.0
        if asked:
            service = np.clip(array[2::3], self._action_min[2::3], self._action_max[2::3])
            self._service(physics, service > threshold)

    def reference_action(self, action):
        """`before_step`'s action arithmetic in plain Python (its test's reference): the
        wheel speeds (2n,) it commands and the service values (n,) it compares, for a finite
        (3n,) action."""
        values = np.asarray(action, dtype=float).tolist()
        lo, hi = self._lo, self._hi
        values = [l if v < l else (h if v > h else v) for v, l, h in zip(values, lo, hi)]
        service = values[2::3]
        del values[2::3]                  # left, right wheel (or v, omega) of courier 0, 1, ...
        if self._normalized:
            w_max = self._wheel_limit
            wheels = []
            for v, w in zip(values[0::2], values[1::2]):
                wheels += (w_max * (v - w), w_max * (v + w))
            values = wheels
        return values, service

    def _service(self, physics, request):
        near = self._near(physics)
        unserved = self._serviced == 0.0
        if self._requests is not None:        # a target with an open request serves again
            unserved = unserved | np.array([self._requests.has_open(i) for i in
                                            range(unserved.shape[1])])[None, :]
        hits = near & request[:, None] & unserved
        now = physics.step_time()
        holders = self._holders if self._traffic is not None else None
        if holders is not None:
            holders.release(near.tolist(), (self._serviced > 0).tolist(), self._rest_ticks)
        for k, i in zip(*np.nonzero(hits)):
            errand = self._layout.target_errand[i]
            # A teammate has served this errand: no service of it, and the courier is told
            # so; but a request open here is the team's too, served by whoever asks first.
            by_teammate = self._team and self._done_by[errand] not in (-1, k)
            if by_teammate and not (self._requests is not None
                                    and self._requests.has_open(int(i))):
                if not self._team_served[k][i]:
                    self._team_served[k][i] = 1.0
                    self.duplicates.append(self._service_entry(errand, i, k, now))
                continue
            if self._world is not None:
                code = self._world.refusal(int(i), now)
                if code:
                    self._refused[k, i] = float(code)
                    continue
            if holders is not None and not holders.may_serve(int(k), int(i)):
                continue
            if self._requests is not None:
                self._requests.serve(int(k), int(i), now)
                if by_teammate or self._serviced[k, i]:
                    continue                  # the errand here is done (the team's, its own)
            self._serviced[k, i] = 1.0
            if self._team:        # the team's errand: done for every courier's row
                self._errands_done[:, errand] = 1.0
                if self._done_by[errand] == -1:
                    self._done_by[errand] = int(k)
                self.served.append(self._service_entry(errand, i, k, now))
            else:
                self._errands_done[k, errand] = 1.0
            item = self._layout.errand_item[errand]
            effect, amount = self._layout.errand_effect[errand]
            if effect == "set":
                self._carrying[k, item] = amount
            else:
                self._carrying[k, item] += amount
        self._reward = float(self._errands_done.mean())
        self._all_done = bool(self._errands_done.all())

    def _service_entry(self, errand, target, courier, now):
        return {"errand": self._layout.errands[errand],
                "target": list(self._layout.targets)[target], "courier": int(courier),
                "time": round(float(now), 6)}

    @property
    def team_errands(self):
        """True when the errands are the team's (several couriers, `team_errands`)."""
        return self._team

    def get_observation(self, physics):
        # One fresh array holds the whole observation: one record per courier (a structured
        # view, `self._row_dtype`), then the time; every entry is a view of it. Few NumPy
        # calls: each costs a microsecond or two (see `observation_values`).
        if self._traffic is not None:
            return self._observation_together(physics)
        if self._world is None and self._requests is None:
            if self._reuse:
                return self._observation_kept(physics)
            flat = self.observation_flat(physics, _K_NEAREST, self._state)
        else:
            extra = self._extra(physics, physics.courier_poses().tolist())
            flat = np.array(observation_values(physics, _K_NEAREST, extra=extra))
        return self._views(flat)

    def _views(self, flat):
        """The observation dict over `flat`: each courier's record's fields, then the time."""
        rows = np.frombuffer(flat, self._row_dtype, self._n)
        names = self._row_dtype.names     # pose, wheel_speed, target_offset, ..., carrying
        observation = collections.OrderedDict(zip(names, map(rows.__getitem__, names)))
        observation["time"] = flat[-1:]
        return observation

    def reuse_observation(self, on: bool = True) -> bool:
        """With `on`, every later observation is written into one array the task keeps, and
        `get_observation` returns the same dict of views of it each time: the same keys, order,
        shapes, dtypes and values to the last bit as a fresh observation (tests/test_suite.py
        compares the two over whole runs), but each step rewrites the arrays of the one
        before. Off (the default), each observation is a fresh array. Returns whether reuse
        is on: only for a task without other couriers, world events or requests (their
        observations are assembled in Python; they stay fresh).

        For a caller that reads each observation before the next step and keeps none of its
        arrays (`hdca_mj.rollout.rollout`, with agents that say so): a fresh array, its
        record view and the 9 views in their dict cost about 10 us a control step in the
        closed loop, about as much as the compiled observation itself."""
        self._reuse = bool(on) and (self._traffic is None and self._world is None
                                    and self._requests is None)
        return self._reuse

    @property
    def reusing_observation(self) -> bool:
        """Whether observations are written into one kept array (`reuse_observation`)."""
        return self._reuse

    def _observation_kept(self, physics):
        """`get_observation` into the kept array (`reuse_observation`): `observation_flat`,
        with the compiled observation's whole argument list bound once (the physics' state
        buffers, the boxes, the task's errand state and the kept array) while the physics'
        buffers are the same objects."""
        kept = self._kept
        buffers = physics.observation_buffers()
        if kept is None or kept[2] is not buffers:
            flat = self.observation_flat(physics, _K_NEAREST, self._state)
            boxes = physics.boxes
            compiled = boxes.tuples is not None and not boxes.event_boxes
            bound = (*buffers, *self._flat[(_K_NEAREST, self._state.shape[1])][0],
                     self._state) if compiled else None
            kept = self._kept = (flat, self._views(flat), buffers, bound)
            return kept[1]
        if kept[3] is None:
            self.observation_flat(physics, _K_NEAREST, self._state, out=kept[0])
        else:
            kernels.observe(*kept[3], physics.step_time(), kept[0])
        return kept[1]

    def _observation_together(self, physics):
        """The observation of n > 1 couriers: every row's values, then what each courier
        senses of the others (`hdca_mj.suite.traffic`), its free distances counting their
        footprints."""
        velocities = physics.courier_velocities()
        if self._holders is not None:
            steps = int(round(self._control_steps(physics)))
            for k, (vx, vy) in enumerate(velocities):
                at_rest = vx * vx + vy * vy < traffic.AT_REST_SPEED ** 2
                self._rest_ticks[k] = self._rest_ticks[k] + steps if at_rest else 0
            self._holders.release(self._near(physics).tolist(),
                                  (self._serviced > 0).tolist(), self._rest_ticks)
            busy = self._holders.busy(self._n)
        else:
            busy = [[0.0] * len(self._layout.targets)] * self._n
        poses = physics.courier_poses().tolist()
        rows, free = self._traffic.sense(poses, velocities)
        extra = self._extra(physics, poses)
        for k in range(self._n):
            extra[k] += rows[k] + busy[k]
            if self._team:
                extra[k] += self._team_served[k]
        flat = np.array(observation_values(physics, _K_NEAREST, extra=extra))
        rows_ = np.frombuffer(flat, self._row_dtype, self._n)
        names = self._row_dtype.names
        observation = collections.OrderedDict(zip(names, map(rows_.__getitem__, names)))
        observation["free_distance"][:] = np.minimum(observation["free_distance"], free)
        observation["time"] = flat[-1:]
        return observation

    def _extra(self, physics, poses):
        """Each courier's observation values after the world's (n lists): its errand state,
        then what it perceives of world events and of requests, where declared."""
        extra = self._state.tolist()
        if self._world is not None:
            static = physics.static_boxes()
            refused = self._refused.tolist()
            for k, (x, y, yaw) in enumerate(poses):
                extra[k] += refused[k] + self._world.perceived(x, y, math.cos(yaw),
                                                               math.sin(yaw), static)
        if self._requests is not None:
            self._requests.update(physics.step_time())
            for k, (x, y, _) in enumerate(poses):
                extra[k] += self._requests.perceived(k, x, y)
        return extra

    def _control_steps(self, physics):
        """Physics steps since the last observation (the control step's; 0 at reset)."""
        now = physics.step_time()
        last, self._last_seen = self._last_seen, now
        if last is None or now <= last:
            return 0
        return (now - last) / physics.model.opt.timestep

    def _near(self, physics):
        """(n, T) bool: each courier's centre within the service radius of each target."""
        xy = physics.courier_poses()[:, :2]
        d = xy[:, None, :] - self._target_xy[None]
        return (d[..., 0] ** 2 + d[..., 1] ** 2) <= self._service_radius ** 2

    def observation_flat(self, physics, k_nearest, extra, out=None):
        """`observation_values(physics, k_nearest, extra)` as a fresh float64 array (or
        written into `out`, an array of its length), computed by the compiled
        `kernels.observe` (the same numbers to the last bit) where the boxes are axis-aligned
        and no world-event blocker stands; `extra` is an (n, E) array."""
        boxes = physics.boxes
        if boxes.tuples is None or boxes.event_boxes:
            values = observation_values(physics, k_nearest, extra=extra.tolist())
            if out is None:
                return np.array(values)
            out[:] = values
            return out
        key = (k_nearest, extra.shape[1])
        bound = self._flat.get(key)
        if bound is None:   # the arguments that stay the same, and the observation's length
            sensed_index = physics.observation_buffers()[3]
            bound = self._flat[key] = (
                (*boxes.kernel_arrays(k_nearest), k_nearest, boxes.footprint_radius,
                 sensing.FREE_DISTANCE_RANGE),
                self._n * (3 + sensed_index.shape[1] + 2 * k_nearest + 2
                           + extra.shape[1]) + 1)
        if out is None:
            out = np.empty(bound[1])
        kernels.observe(*physics.observation_buffers(), *bound[0], extra, physics.step_time(),
                        out)
        return out

    def after_step(self, physics):
        if self._world is not None:
            self._world.update_blockers(physics, physics.step_time())

    @property
    def world_events(self):
        """The declared world events (a tuple; empty without events), requests included."""
        return tuple(self._events)

    @property
    def requests(self):
        """The episode's requests (`hdca_mj.suite.requests.Book`; None without any)."""
        return self._requests

    def get_reward(self, physics):
        return self._reward

    def get_termination(self, physics):
        if self._terminate_when_done and self._all_done and (
                self._requests is None or not self._requests.pending()):
            return 0.0
        return None
