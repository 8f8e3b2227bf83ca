"""Office domain: up to 3 differential-drive couriers running errands in a world of hallways.

A world is data (hdca_mj/suite/world.py; the format: assets/README.md): its MJCF holds the
geometry (blocks, walls, hallway obstacles, target sites) and its manifest the layout
(intersections, hallway segments, targets with their approach points) and the errand
catalogue (which target serves which errand, what a courier carries at the start and after
a service). The default world is the paper's office (assets/office.xml with
assets/office.world.toml): a 4x4 grid of 2 m hallways around 9 office blocks, 3 hallway
obstacles, 5 targets. SI units throughout (m, rad, s).

Only `Physics` knows MJCF names; the `Errands` task and the agent see arrays.
"""
from __future__ import annotations

import collections
import logging
import math
import numbers
import operator

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from hdca_mj.suite import events as world_events
from hdca_mj.suite import kernels
from hdca_mj.suite import world as world_module
from hdca_mj.suite.world import World, WorldError, load_world

SUITE = containers.TaggedTasks()

MAX_ROBOTS = world_module.MAX_ROBOTS

_DEFAULT_TIME_LIMIT = 120.0
_K_NEAREST = 6         # obstacle_offset: the 6 nearest static boxes
# free_distance: how far the courier's footprint can drive straight ahead / back before it
# touches a static box, up to this range (m; beyond it the value is the range). A courier's
# speed control needs a few tenths of a metre of it.
FREE_DISTANCE_RANGE = 1.0
_CELL = 0.5            # cell size (m) of the nearest-box candidate lists
_CELL_INV = 1.0 / _CELL
_CELL_TABLES: dict = {}  # (boxes, what) -> per-cell box lists; see Physics._shared_cells
# The courier centre within this distance of a target site can be serviced there (> the 1.0 m
# from an approach point to its site).
_DEFAULT_SERVICE_RADIUS = 1.2
# The control step: the HDCA domain's cognitive step `cognition.dt` (tasks/office_errands.toml),
# so that an agent's cognition runs at world time (tests/test_policy.py checks they agree).
DEFAULT_CONTROL_TIMESTEP = 0.1
# A random start (start="random") keeps at least this clearance from every static box, m.
_RANDOM_START_CLEARANCE = 0.1
_TASK_KWARGS = ("start", "n_robots", "start_yaw", "control_timestep", "service_radius",
                "terminate_when_done", "normalized_actions", "world", "events")


def get_model_and_assets(n_robots=MAX_ROBOTS, world=None, events=()):
    """The world's MJCF string with couriers 0..n_robots-1, and its assets dict.

    `world`: a `World`, a shipped world's name, a manifest or MJCF path (None: the office).
    The couriers (bodies with cameras and sites, contact excludes, actuators, sensors, one
    proximity sensor per target) are made from the courier template for n_robots.
    `events` (parsed, `parse_events`): one blocker body per hallway_blocked event is added
    (`events.insert_blockers`).
    """
    n_robots = _check_n_robots(n_robots)
    xml = world_module.build_mjcf(load_world(world), n_robots)
    return world_events.insert_blockers(xml, events), {}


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
def _is_real(x):
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _check_n_robots(n_robots):
    if (not isinstance(n_robots, numbers.Integral) or isinstance(n_robots, bool)
            or not 1 <= n_robots <= MAX_ROBOTS):
        raise ValueError(f"n_robots {n_robots!r}: valid choices are 1, 2, 3")
    return int(n_robots)


def _check_positive(name, value):
    if not _is_real(value) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} {value!r}: valid range is a finite number > 0")
    return float(value)


def _check_control_timestep(value, physics_timestep):
    message = (f"control_timestep {value!r}: valid range is a whole multiple of the physics "
               f"timestep {physics_timestep:g} s (> 0)")
    if not _is_real(value) or not math.isfinite(value) or value <= 0:
        raise ValueError(message)
    n = value / physics_timestep
    if n < 0.5 or abs(n - round(n)) > 1e-6:
        raise ValueError(message)
    return float(value)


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
    if len(point) != 2 or not all(_is_real(v) and math.isfinite(v) for v in point):
        raise ValueError(message)
    x, y = float(point[0]), float(point[1])
    (xlo, ylo), (xhi, yhi) = w.interior
    if not (xlo < x < xhi and ylo < y < yhi) or physics.clearance_at([[x, y]])[0] < 0.0:
        raise ValueError(message)
    return x, y


# ---------------------------------------------------------------------------------------------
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
    events (default none: a list of world events, see `hdca_mj.suite.events`).
    `random`: a seed or `np.random.RandomState` for the random start heading and point.
    """
    unknown = sorted(set(task_kwargs) - set(_TASK_KWARGS))
    if unknown:
        raise ValueError(f"task kwarg {unknown[0]!r}: valid choices are "
                         f"{', '.join(_TASK_KWARGS + ('time_limit', 'random'))}")
    time_limit = _check_positive("time_limit", time_limit)
    n_robots = _check_n_robots(task_kwargs.pop("n_robots", 1))
    world = load_world(task_kwargs.pop("world", None))
    events = parse_events(task_kwargs.pop("events", None), world=world)
    physics = Physics.from_xml_string(*get_model_and_assets(n_robots, world, events))
    control_timestep = _check_control_timestep(
        task_kwargs.pop("control_timestep", DEFAULT_CONTROL_TIMESTEP),
        float(physics.model.opt.timestep))
    if task_kwargs.get("start") is None:
        task_kwargs["start"] = world.default_start
    if events:
        task_kwargs["events"] = events
    task = Errands(physics=physics, random=random, **task_kwargs)
    environment_kwargs = environment_kwargs or {}
    return control.Environment(physics, task, time_limit=time_limit,
                               control_timestep=control_timestep, **environment_kwargs)


# The clip ufunc (np.clip's wrapper costs more than the clipping itself).
_clip = (getattr(np, "_core", None) or np.core).umath.clip


def _yaw(w, x, y, z):
    """Heading (rad, in (-pi, pi]) of the unit quaternion (w, x, y, z): its rotation of the x
    axis, projected on the floor."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _ray_to_rounded_boxes(x, y, ux, uy, boxes, r, limit):
    """Least s in [0, limit] where the circle of radius r at (x, y) + s (ux, uy) touches one
    of the axis-aligned `boxes` (lo x, lo y, hi x, hi y, index); `limit` if none; 0 if it
    touches at s = 0."""
    best = limit
    for lx, ly, hx, hy, _ in boxes:
        dx = lx - x if x < lx else (x - hx if x > hx else 0.0)
        dy = ly - y if y < ly else (y - hy if y > hy else 0.0)
        if dx * dx + dy * dy <= r * r:
            return 0.0
        if dx > r + best or dy > r + best:
            continue
        # The two rectangles of the rounded box, then its four corner circles.
        for ax0, ay0, ax1, ay1 in ((lx - r, ly, hx + r, hy), (lx, ly - r, hx, hy + r)):
            t0, t1 = 0.0, best
            for p, u, lo, hi in ((x, ux, ax0, ax1), (y, uy, ay0, ay1)):
                if u == 0.0:
                    if not lo <= p <= hi:
                        t0, t1 = 1.0, 0.0
                        break
                    continue
                a, b = (lo - p) / u, (hi - p) / u
                if a > b:
                    a, b = b, a
                t0, t1 = max(t0, a), min(t1, b)
                if t0 > t1:
                    break
            if t0 <= t1:
                best = t0
        for cx, cy in ((lx, ly), (lx, hy), (hx, ly), (hx, hy)):
            ox, oy = x - cx, y - cy
            b = ox * ux + oy * uy
            disc = b * b - (ox * ox + oy * oy - r * r)
            if disc >= 0.0:
                t = -b - math.sqrt(disc)
                if 0.0 <= t < best:
                    best = t
    return best


def _rays_both_ways(x, y, ux, uy, boxes, r, limit):
    """(ahead, behind): `_ray_to_rounded_boxes` along (ux, uy) and along (-ux, -uy), in one
    pass over the boxes, to the last bit the same numbers: reversing the ray negates each
    slab's entry and exit parameters and the circle term b exactly (IEEE negation), so the
    backward ray's arithmetic is the forward one's with signs flipped; each direction keeps
    its own `best` and its own pruning, as two calls would."""
    ahead = behind = limit
    rr = r * r
    for lx, ly, hx, hy, _ in boxes:
        dx = lx - x if x < lx else (x - hx if x > hx else 0.0)
        dy = ly - y if y < ly else (y - hy if y > hy else 0.0)
        if dx * dx + dy * dy <= rr:
            return 0.0, 0.0
        # The box's extent across and along the ray's line (box centre offset (ex, ey), half
        # sizes (wx, wy)): the centre's path meets the box grown by r only where |across| <= r,
        # at t within [along - spread - r, along + spread + r]. Boxes that cannot give a t in
        # [0, best) are skipped (1e-9: rounding), which changes no result.
        ex, ey = 0.5 * (lx + hx) - x, 0.5 * (ly + hy) - y
        wx, wy = 0.5 * (hx - lx), 0.5 * (hy - ly)
        if abs(ex * uy - ey * ux) - (wx * abs(uy) + wy * abs(ux)) > r + 1e-9:
            continue
        along, spread = ex * ux + ey * uy, wx * abs(ux) + wy * abs(uy) + r + 1e-9
        fwd = (not (dx > r + ahead or dy > r + ahead)
               and along + spread >= 0.0 and along - spread <= ahead)
        bwd = (not (dx > r + behind or dy > r + behind)
               and spread - along >= 0.0 and -along - spread <= behind)
        if not (fwd or bwd):
            continue
        for ax0, ay0, ax1, ay1 in ((lx - r, ly, hx + r, hy), (lx, ly - r, hx, hy + r)):
            # Per axis the forward entry/exit [a, b]; backward it is [-b, -a].
            lo_f, hi_f, lo_b, hi_b, hit = 0.0, ahead, 0.0, behind, True
            for p, u, lo, hi in ((x, ux, ax0, ax1), (y, uy, ay0, ay1)):
                if u == 0.0:
                    if not lo <= p <= hi:
                        hit = False
                        break
                    continue
                a, b = (lo - p) / u, (hi - p) / u
                if a > b:
                    a, b = b, a
                lo_f, hi_f = max(lo_f, a), min(hi_f, b)
                lo_b, hi_b = max(lo_b, -b), min(hi_b, -a)
            if hit:
                if fwd and lo_f <= hi_f:
                    ahead = lo_f
                if bwd and lo_b <= hi_b:
                    behind = lo_b
        for cx, cy in ((lx, ly), (lx, hy), (hx, ly), (hx, hy)):
            ox, oy = x - cx, y - cy
            b = ox * ux + oy * uy
            disc = b * b - (ox * ox + oy * oy - rr)
            if disc >= 0.0:
                root = math.sqrt(disc)
                t = -b - root
                if fwd and 0.0 <= t < ahead:
                    ahead = t
                t = b - root
                if bwd and 0.0 <= t < behind:
                    behind = t
    return ahead, behind


def _sqnorm(v):
    """Squared norm over the last axis."""
    return np.vecdot(v, v) if hasattr(np, "vecdot") else np.einsum("...i,...i->...", v, v)


_WORLDS: dict = {}   # the manifest text of a model -> its World


def _world_of(m):
    """The `World` a compiled model was built for: its manifest, carried as the custom text
    element `world.TEXT_NAME` (so a copied or reloaded Physics knows it too)."""
    i = mj.mj_name2id(m, mj.mjtObj.mjOBJ_TEXT, world_module.TEXT_NAME)
    if i < 0:
        raise WorldError(f"model: no custom text {world_module.TEXT_NAME!r}: build the MJCF "
                         "with hdca_mj.suite.world.build_mjcf (or office.get_model_and_assets)")
    adr, size = int(m.text_adr[i]), int(m.text_size[i])
    text = bytes(m.text_data[adr:adr + size - 1]).decode()
    w = _WORLDS.get(text)
    if w is None:
        w = _WORLDS[text] = world_module.world_from_json(text)
    return w


# ---------------------------------------------------------------------------------------------
class Physics(mujoco.Physics):
    """Physics of the office: the only code that knows MJCF names.

    All accessors return fresh NumPy arrays with a leading courier axis n (world frame: x east,
    y north; courier frame: x forward, y left).
    """

    def _reload_from_data(self, data):
        super()._reload_from_data(data)
        self._build_index()

    def _build_index(self):
        m = self.model.ptr
        self._m, self._d = m, self.data.ptr
        # Views of MuJoCo's buffers, kept: each `MjData` attribute access builds a new array.
        self._qpos_view, self._sensor_view, self._ctrl_view = (
            self._d.qpos, self._d.sensordata, self._d.ctrl)
        self._rk4 = m.opt.integrator == mj.mjtIntegrator.mjINT_RK4
        self._timestep = m.opt.timestep        # read once: `m.opt` builds a wrapper per access
        self._step_times: dict[int, float] = {}  # `step_time` per number of steps taken

        def oid(objtype, name):
            i = mj.mj_name2id(m, objtype, name)
            if i < 0:
                raise KeyError(f"office model has no {objtype.name} {name!r}")
            return i

        n = 0
        while n < MAX_ROBOTS and mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, f"courier{n}") >= 0:
            n += 1
        self._n = n
        J, A, S, G, B = (mj.mjtObj.mjOBJ_JOINT, mj.mjtObj.mjOBJ_ACTUATOR, mj.mjtObj.mjOBJ_SENSOR,
                         mj.mjtObj.mjOBJ_GEOM, mj.mjtObj.mjOBJ_BODY)
        ks = range(n)
        roots = [oid(J, f"courier{k}_root") for k in ks]
        self._qpos_idx = (m.jnt_qposadr[roots][:, None] + np.arange(7)).reshape(n, 7)
        self._root_dof_idx = (m.jnt_dofadr[roots][:, None] + np.arange(6)).reshape(n, 6)
        wheels = [[oid(J, f"courier{k}_{s}_wheel") for s in ("left", "right")] for k in ks]
        self._wheel_qpos_idx = m.jnt_qposadr[np.array(wheels, dtype=int).reshape(n, 2)]
        self._wheel_dof_idx = m.jnt_dofadr[np.array(wheels, dtype=int).reshape(n, 2)]
        self._act_idx = np.array(
            [[oid(A, f"courier{k}_{s}") for s in ("left", "right")] for k in ks],
            dtype=int).reshape(n, 2)
        self._ctrl_in_order = (m.nu == 2 * n
                               and np.array_equal(self._act_idx.ravel(), np.arange(2 * n)))
        self._ctrl_index = self._act_idx.ravel().copy()   # ctrl of courier k's wheels: 2k, 2k+1
        world = self.world = _world_of(m)
        targets = world.targets
        to_target = np.array([[oid(S, f"courier{k}_to_{t}") for t in targets] for k in ks],
                             dtype=int).reshape(n, len(targets))
        self._to_target_idx = m.sensor_adr[to_target][..., None] + np.arange(2)  # (n, T, 2)
        speed = np.array([[oid(S, f"courier{k}_{s}_speed") for s in ("left", "right")]
                          for k in ks], dtype=int).reshape(n, 2)
        self._wheel_sensor_idx = m.sensor_adr[speed]                           # (n, 2)
        # Per courier: its [left, right wheel speed, 5 x (target offset x, y)] from sensordata.
        self._sensed_getters = [
            operator.itemgetter(*self._wheel_sensor_idx[k].tolist(),
                                *self._to_target_idx[k].ravel().tolist()) for k in ks]
        self._qpos_start = [int(i) for i in m.jnt_qposadr[roots]]
        self._qpos_start_array = np.array(self._qpos_start, dtype=np.int64)
        self._sensed_index = np.array(
            [[*self._wheel_sensor_idx[k].tolist(), *self._to_target_idx[k].ravel().tolist()]
             for k in ks], dtype=np.int64).reshape(n, -1)
        self._z0 = float(m.body_pos[oid(B, "courier0"), 2])

        # Static geoms (all boxes) and who owns each geom.
        names = [mj.mj_id2name(m, G, i) or "" for i in range(m.ngeom)]
        self._static_ids = np.array([i for i, nm in enumerate(names)
                                     if world_module.is_static(nm)], dtype=int)
        self._static_names = tuple(names[i] for i in self._static_ids)
        if np.any(m.geom_type[self._static_ids] != mj.mjtGeom.mjGEOM_BOX):
            raise ValueError("office model: every block, wall and obstacle must be a box")
        self._floor_id = oid(G, "floor")
        self._geom_owner = np.full(m.ngeom, -1, dtype=int)
        courier_bodies = {oid(B, f"courier{k}"): k for k in ks}
        for g in range(m.ngeom):
            k = courier_bodies.get(int(m.body_rootid[m.geom_bodyid[g]]))
            if k is not None:
                self._geom_owner[g] = k
        self._static_mask = np.zeros(m.ngeom, dtype=bool)
        self._static_mask[self._static_ids] = True
        # World events' blockers (mocap boxes; none without events): touching one is a
        # contact like a wall's; standing in the office they are boxes of the observation.
        self._blocker_mocap = []
        for g, nm in enumerate(names):
            if nm.startswith("event_blocker"):
                self._static_mask[g] = True
                self._blocker_mocap.append(int(m.body_mocapid[m.geom_bodyid[g]]))
        self._event_boxes = []

        # Static poses from kinematics on scratch data (static geoms never move).
        scratch = mj.MjData(m)
        mj.mj_kinematics(m, scratch)
        self._box_center = scratch.geom_xpos[self._static_ids, :2].copy()          # (M, 2)
        self._box_rot = scratch.geom_xmat[self._static_ids].reshape(-1, 3, 3)[:, :2, :2].copy()
        self._box_half = m.geom_size[self._static_ids, :2].copy()                  # (M, 2)
        self._box_lo = self._box_center - self._box_half
        self._box_hi = self._box_center + self._box_half
        self._boxes_axis_aligned = bool(np.allclose(self._box_rot, np.eye(2), atol=1e-12))
        # The boxes as Python tuples (lo x, lo y, hi x, hi y, index) for `_nearest_offsets`,
        # and its per-cell candidate lists (built per K on first use).
        self._box_tuples = (
            [tuple(lo) + tuple(hi) + (i,) for i, (lo, hi) in
             enumerate(zip(self._box_lo.tolist(), self._box_hi.tolist()))]
            if self._boxes_axis_aligned else None)
        self._box_key = (tuple(self._box_tuples) if self._box_tuples is not None else None,
                         _CELL)
        self._cell_origin = self._box_lo.min(axis=0).tolist()
        self._cell_count = np.ceil((self._box_hi.max(axis=0) - self._box_lo.min(axis=0))
                                   / _CELL).astype(int).tolist()
        self._candidates = {}
        self._ahead_cells = None
        self._flat = {}                         # `observation_flat`'s arguments, per (K, E)
        target_sites = [oid(mj.mjtObj.mjOBJ_SITE, f"target_{t}") for t in targets]
        self._target_xy = scratch.site_xpos[target_sites, :2].copy()               # (T, 2)

        # Robot constants, read from the model.
        self.robot_radius = float(m.geom_size[oid(G, "courier0_chassis"), 0])
        self.wheel_radius = float(m.geom_size[oid(G, "courier0_left_wheel"), 0])
        self.axle_track = float(m.body_pos[oid(B, "courier0_left_wheel"), 1]
                                - m.body_pos[oid(B, "courier0_right_wheel"), 1])
        self.wheel_speed_limit = float(m.actuator_ctrlrange[oid(A, "courier0_left"), 1])
        # The courier's footprint: the circle about its centre that holds every geom that can
        # touch the office (the wheel spheres stick out beyond the chassis).
        root = oid(B, "courier0")
        reach = 0.0
        for g in range(m.ngeom):
            if (int(m.body_rootid[m.geom_bodyid[g]]) != root
                    or (m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0)):
                continue
            offset = scratch.geom_xpos[g, :2] - scratch.xpos[root, :2]
            size = m.geom_size[g]
            extent = math.hypot(size[0], size[1]) if m.geom_type[g] == mj.mjtGeom.mjGEOM_BOX \
                else float(size[0])
            reach = max(reach, float(np.hypot(*offset)) + extent)
        self.footprint_radius = reach

    def step(self, nstep=1):
        """`mujoco.Physics.step` with less Python around the same MuJoCo calls.

        Same semantics as dm-control's (legacy) step: mj_step2, mj_step(nstep - 1), mj_step1,
        so positions, sensors and contacts are in sync with the state afterwards (RK4: mj_step
        then mj_step1); a new MuJoCo warning raises PhysicsError (or logs, when suppressed).
        """
        m, d = self._m, self._d
        before = self._warnings.tolist()
        if not self.legacy_step:
            mj.mj_step(m, d, nstep)
        else:
            if self._rk4:
                mj.mj_step(m, d, nstep)
            else:
                mj.mj_step2(m, d)
                if nstep > 1:
                    mj.mj_step(m, d, nstep - 1)
            mj.mj_step1(m, d)
        after = self._warnings.tolist()
        if after != before:
            names = [name for name, b, a in zip(mj.mjtWarning.__members__, before, after)
                     if a > b]
            message = ("Physics state is invalid. Warning(s) raised: " + ", ".join(names))
            if self._warnings_cause_exception:
                raise control.PhysicsError(message)
            logging.warning(message)

    # -- state ----------------------------------------------------------------------------------
    def n_couriers(self):
        """Number of couriers in the model (1..3)."""
        return self._n

    def courier_poses(self):
        """(n, 3) [x, y, yaw] of each courier in the world frame (yaw in (-pi, pi])."""
        q = self._qpos_view.tolist()
        return np.array([(q[a], q[a + 1], _yaw(*q[a + 3:a + 7])) for a in self._qpos_start])

    def wheel_speeds(self):
        """(n, 2) [left, right] wheel joint speeds, rad/s (positive drives forward)."""
        return self._sensor_view.take(self._wheel_sensor_idx)

    def target_offsets(self):
        """(n, T, 2) each target site in each courier's frame (proximity sensors), metres."""
        return self._sensor_view.take(self._to_target_idx)

    def _candidate_cells(self, k_nearest):
        """cells[ix][iy]: the boxes that can be among the K nearest to any point of that cell.

        The office's bounding box is cut into _CELL x _CELL squares. For a cell C and a box b,
        let lo(b) / hi(b) be the least / greatest distance from a point of C to b (hi at a
        corner of C: the distance to a box is convex), and R the K-th smallest hi. Every point
        of C has K boxes within R, so a box with lo(b) > R is farther than K others from every
        point of C: dropping it changes nothing, ties included. Boxes keep their order.
        """
        k = max(1, min(k_nearest, len(self._box_tuples)))
        nx, ny = self._cell_count
        ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        c_lo = np.stack([ix, iy], axis=-1) * _CELL + self._cell_origin          # (nx, ny, 2)
        c_lo = c_lo[:, :, None, :]                                             # (nx, ny, 1, 2)
        c_hi = c_lo + _CELL
        gap = np.maximum(0.0, np.maximum(self._box_lo - c_hi, c_lo - self._box_hi))
        near = np.hypot(gap[..., 0], gap[..., 1])                              # (nx, ny, M)
        far = np.zeros_like(near)
        for cx in (c_lo[..., 0], c_hi[..., 0]):
            for cy in (c_lo[..., 1], c_hi[..., 1]):
                corner = np.stack(np.broadcast_arrays(cx, cy), axis=-1)
                off = np.clip(corner, self._box_lo, self._box_hi) - corner
                far = np.maximum(far, np.hypot(off[..., 0], off[..., 1]))
        reach = np.sort(far, axis=-1)[..., k - 1:k] + 1e-9                     # rounding
        keep = near <= reach
        return [[[b for b, kept in zip(self._box_tuples, keep[i, j]) if kept]
                 for j in range(ny)] for i in range(nx)]

    def observation_arrays(self, k_nearest=6):
        """(pose (n,3), wheel_speed (n,2), target_offset (n,5,2), obstacle_offset (n,K,2),
        free_distance (n,2)).

        The same values as the separate accessors, computed together (every control step).
        The arrays are fresh (views into one fresh array, never into MuJoCo memory).
        """
        k = min(k_nearest, len(self._static_ids))          # K > the boxes: all of them
        values = self.observation_values(k)
        n = self._n
        nt = len(self.world.targets)
        e = 5 + 2 * nt
        rows = np.array(values[:-1]).reshape(n, e + 2 + 2 * k)
        return (rows[:, 0:3], rows[:, 3:5], rows[:, 5:e].reshape(n, nt, 2),
                rows[:, e:e + 2 * k].reshape(n, k, 2), rows[:, e + 2 * k:])

    def observation_values(self, k_nearest=6, extra=None):
        """The observation as one flat list of floats: per courier k, 7 + 2T + 2K +
        len(extra[k]) values [x, y, yaw, left and right wheel speed, the T target offsets
        (x, y), the K
        obstacle offsets (x, y), the free distance ahead and behind, *extra[k]], then the
        time. Offsets in the courier frame;
        K <= the number of static boxes; `extra` (optional) holds a list per courier.

        This runs every control step. Each NumPy call on these tiny arrays costs one to two
        microseconds (more right after mj_step has filled the caches), which made NumPy the
        largest cost of a control step; with n <= 3 couriers and 16 boxes, scalar Python and
        one array built by the caller is cheaper (see `_nearest_offsets`).
        """
        q = self._qpos_view.tolist()
        sensed = self._sensor_view.tolist()
        cos, sin = math.cos, math.sin
        values = []
        for k, a in enumerate(self._qpos_start):
            x, y = q[a], q[a + 1]
            yaw = _yaw(*q[a + 3:a + 7])
            values += (x, y, yaw)
            values += self._sensed_getters[k](sensed)     # wheel speeds, target offsets
            c, s = cos(yaw), sin(yaw)
            values += self._nearest_offsets(x, y, c, s, k_nearest)
            values += self._free_distances(x, y, c, s)
            if extra is not None:
                values += extra[k]
        values.append(self.step_time())
        return values

    def observation_flat(self, k_nearest, extra):
        """`observation_values(k_nearest, extra)` as a fresh float64 array, computed by the
        compiled `kernels.observe` (the same numbers to the last bit) where the boxes are
        axis-aligned and no world-event blocker stands; `extra` is an (n, E) array."""
        if self._box_tuples is None or self._event_boxes:
            return np.array(self.observation_values(k_nearest, extra=extra.tolist()))
        key = (k_nearest, extra.shape[1])
        bound = self._flat.get(key)
        if bound is None:   # the arguments that stay the same, and the observation's length
            bound = self._flat[key] = (
                (self._qpos_view, self._qpos_start_array, self._sensor_view,
                 self._sensed_index, *self._kernel_arrays(k_nearest), k_nearest,
                 self.footprint_radius, FREE_DISTANCE_RANGE),
                self._n * (3 + self._sensed_index.shape[1] + 2 * k_nearest + 2
                           + extra.shape[1]) + 1)
        out = np.empty(bound[1])
        kernels.observe(*bound[0], extra, self.step_time(), out)
        return out

    def _kernel_arrays(self, k_nearest):
        """The boxes and the per-cell candidate lists of `_nearest_offsets` (K) and
        `_free_distances`, as the flat arrays of `kernels.observe` (built once per process
        for each office, like the lists)."""
        if self._candidates.get(k_nearest) is None:
            self._candidates[k_nearest] = self._shared_cells(
                ("nearest", k_nearest), lambda: self._candidate_cells(k_nearest))
        if self._ahead_cells is None:
            reach = FREE_DISTANCE_RANGE + self.footprint_radius
            self._ahead_cells = self._shared_cells(("within", reach),
                                                   lambda: self._cells_within(reach))
        key = (self._box_key, "flat", k_nearest)
        flat = _CELL_TABLES.get(key)
        if flat is None:
            boxes = np.array([b[:4] for b in self._box_tuples], dtype=np.float64)
            flat = _CELL_TABLES[key] = (
                boxes, float(self._cell_origin[0]), float(self._cell_origin[1]), _CELL_INV,
                int(self._cell_count[0]), int(self._cell_count[1]),
                *kernels.flat_cells(self._candidates[k_nearest]),
                *kernels.flat_cells(self._ahead_cells))
        return flat

    def step_time(self):
        """Simulated time from the number of physics steps taken (MuJoCo's `time` adds the
        timestep at every step, so it drifts: 33.19999999999853 for 33.2)."""
        steps = round(self._d.time / self._timestep)
        t = self._step_times.get(steps)
        if t is None:
            t = self._step_times[steps] = round(steps * self._timestep, 9)
        return t

    def _nearest_offsets(self, x, y, c, s, k_nearest):
        """Flat [x0, y0, x1, y1, ...]: offsets from the point (x, y) to the nearest points of
        the K nearest static boxes, nearest first, in the frame of heading (cos, sin) = (c, s).

        Equally near boxes keep the `office_map` order. One pass over the boxes in scalar Python
        (the boxes are axis-aligned; otherwise one vectorised pass over rotated boxes).
        """
        if self._box_tuples is None:
            off = self._box_offsets(np.array([[x, y]]))[0]
            near = [(dx * dx + dy * dy, i, dx, dy)
                    for i, (dx, dy) in enumerate(off.tolist())]
        else:
            cells = self._candidates.get(k_nearest)
            if cells is None:
                cells = self._candidates[k_nearest] = self._shared_cells(
                    ("nearest", k_nearest), lambda: self._candidate_cells(k_nearest))
            fx = (x - self._cell_origin[0]) * _CELL_INV
            fy = (y - self._cell_origin[1]) * _CELL_INV
            nx, ny = self._cell_count
            boxes = (cells[int(fx)][int(fy)] if 0.0 <= fx < nx and 0.0 <= fy < ny
                     else self._box_tuples)       # outside the office (or NaN): every box
            if self._event_boxes:                 # blockers standing now (world events)
                boxes = list(boxes) + self._event_boxes
            near = []
            for lx, ly, hx, hy, i in boxes:
                dx = lx - x if x < lx else (hx - x if x > hx else 0.0)
                dy = ly - y if y < ly else (hy - y if y > hy else 0.0)
                near.append((dx * dx + dy * dy, i, dx, dy))
        near.sort()
        out = []
        for _, _, dx, dy in near[:k_nearest]:
            out += (dx * c + dy * s, dy * c - dx * s)      # R(yaw)^T (dx, dy)
        return out

    def _free_distances(self, x, y, c, s):
        """[ahead, behind]: how far the footprint circle at (x, y) can move along the heading
        (cos, sin) = (c, s), forward and backward, before it touches a static box; capped at
        FREE_DISTANCE_RANGE, 0 where it touches already.

        Exact for the circle: the ray of its centre against each box grown by the radius (a
        rounded box: two grown rectangles and four corner circles); a rotated box in its own
        frame.
        """
        r = self.footprint_radius
        if self._box_tuples is None:                       # some box is rotated
            out = [FREE_DISTANCE_RANGE, FREE_DISTANCE_RANGE]
            for centre, rot, half in zip(self._box_center.tolist(), self._box_rot.tolist(),
                                         self._box_half.tolist()):
                dx, dy = x - centre[0], y - centre[1]          # R^T (p - c), R^T u
                px, py = rot[0][0] * dx + rot[1][0] * dy, rot[0][1] * dx + rot[1][1] * dy
                ux, uy = rot[0][0] * c + rot[1][0] * s, rot[0][1] * c + rot[1][1] * s
                box = [(-half[0], -half[1], half[0], half[1], 0)]
                out = [min(out[0], _ray_to_rounded_boxes(px, py, ux, uy, box, r, out[0])),
                       min(out[1], _ray_to_rounded_boxes(px, py, -ux, -uy, box, r, out[1]))]
            return out
        if self._ahead_cells is None:
            reach = FREE_DISTANCE_RANGE + self.footprint_radius
            self._ahead_cells = self._shared_cells(("within", reach),
                                                   lambda: self._cells_within(reach))
        fx = (x - self._cell_origin[0]) * _CELL_INV
        fy = (y - self._cell_origin[1]) * _CELL_INV
        nx, ny = self._cell_count
        boxes = (self._ahead_cells[int(fx)][int(fy)] if 0.0 <= fx < nx and 0.0 <= fy < ny
                 else self._box_tuples)
        if self._event_boxes:                     # blockers standing now (world events)
            boxes = list(boxes) + self._event_boxes
        return _rays_both_ways(x, y, c, s, boxes, r, FREE_DISTANCE_RANGE)

    def _shared_cells(self, what, build):
        """Per-cell box lists, built once per process for each office (its boxes) and `what`:
        building them costs more than a tenth of a run, and every episode of every run in
        the same office needs the same ones. Immutable (tuples), so nothing is shared that a
        run could change."""
        key = (self._box_key, what)
        cells = _CELL_TABLES.get(key)
        if cells is None:
            cells = _CELL_TABLES[key] = tuple(tuple(tuple(cell) for cell in column)
                                              for column in build())
        return cells

    def _cells_within(self, reach):
        """cells[ix][iy]: the boxes within `reach` of some point of that cell."""
        nx, ny = self._cell_count
        out = []
        for i in range(nx):
            column = []
            for j in range(ny):
                lx = self._cell_origin[0] + i * _CELL
                ly = self._cell_origin[1] + j * _CELL
                column.append([b for b in self._box_tuples
                               if max(b[0] - (lx + _CELL), lx - b[2], 0.0) ** 2
                               + max(b[1] - (ly + _CELL), ly - b[3], 0.0) ** 2 <= reach ** 2])
            out.append(column)
        return out

    def set_event_blockers(self, boxes):
        """Places blocker b (world events) on the box (lo x, lo y, hi x, hi y) boxes[b], or
        parks it outside the office where boxes[b] is None. Blockers standing in the office
        are boxes of `free_distance` and `obstacle_offset` from now on (the nearest-box
        order: after every static box)."""
        if len(boxes) != len(self._blocker_mocap):
            raise ValueError(f"{len(boxes)} blocker boxes for {len(self._blocker_mocap)} "
                             "blockers")
        m = len(self._static_ids)
        self._event_boxes = []
        for i, (mocap, box) in enumerate(zip(self._blocker_mocap, boxes)):
            z = float(self._d.mocap_pos[mocap, 2])
            if box is None:
                self._d.mocap_pos[mocap] = (world_events.PARK[0] - 2 * i,
                                            world_events.PARK[1], z)
                continue
            lx, ly, hx, hy = box
            self._d.mocap_pos[mocap] = ((lx + hx) / 2, (ly + hy) / 2, z)
            self._event_boxes.append((lx, ly, hx, hy, m + i))

    def static_boxes(self):
        """The static boxes as (lo x, lo y, hi x, hi y, index) tuples (axis-aligned)."""
        return self._box_tuples

    def obstacle_offsets(self, k_nearest=6):
        """(n, K, 2) nearest points of the K nearest static geoms, courier frame, nearest first.

        Static geoms are the blocks, walls and obstacles (boxes); K is at most their number. A
        point inside a box is its own nearest point (offset 0). Equally near boxes come in
        `office_map` order.
        """
        return self.observation_arrays(k_nearest)[3]

    def target_positions(self):
        """(T, 2) target site positions in the world frame, canonical order."""
        return self._target_xy.copy()

    def _box_offsets(self, points):
        """World-frame vectors (P, M, 2) from each point to the nearest point of each box."""
        p = points[:, None, :]
        if self._boxes_axis_aligned:
            off = _clip(p, self._box_lo, self._box_hi)                   # nearest point
            off -= p
            return off
        d = p - self._box_center                                          # (P, M, 2)
        r = self._box_rot                                                 # (M, 2, 2)
        local = np.einsum("pmj,mji->pmi", d, r)                           # R^T d
        delta = _clip(local, -self._box_half, self._box_half) - local
        return np.einsum("mij,pmj->pmi", r, delta)                        # R (clamp - local)

    def clearance_at(self, points):
        """(P,) distance from a courier's footprint circle (`footprint_radius`, wheels
        included) at each (x, y) point to any static geom, m."""
        off = self._box_offsets(np.asarray(points, dtype=float).reshape(-1, 2))
        return np.sqrt(_sqnorm(off).min(axis=1)) - self.footprint_radius

    def clearances(self):
        """(n,) distance from each courier's footprint circle to the nearest static geom, m."""
        return self.clearance_at(self.courier_poses()[:, :2])

    def wall_contacts(self):
        """(n,) number of contacts between each courier and static geoms other than the floor."""
        ncon = self._d.ncon
        if ncon == 0:
            return np.zeros(self._n, dtype=int)
        g = self._d.contact.geom[:ncon]
        owner = self._geom_owner[g]                                       # (ncon, 2)
        static = self._static_mask[g]
        hits = np.concatenate([owner[:, 0][static[:, 1] & (owner[:, 0] >= 0)],
                               owner[:, 1][static[:, 0] & (owner[:, 1] >= 0)]])
        return np.bincount(hits, minlength=self._n)

    def contact_margin(self):
        """The largest geom margin of the model (m): MuJoCo makes a contact between two geoms
        only when they are nearer than their margin (the larger of the two)."""
        return float(self._m.geom_margin.max(initial=0.0))

    def time(self):
        return self._d.time

    # -- commands -------------------------------------------------------------------------------
    def set_wheel_speeds(self, k, left, right):
        """Command courier k's wheel speeds (rad/s; clamped to +-wheel_speed_limit by MuJoCo)."""
        self._d.ctrl[self._act_idx[k]] = (left, right)

    def set_all_wheel_speeds(self, speeds):
        """Command all wheels at once: speeds (n, 2) or flat (2n,) [left, right, ...] rad/s."""
        if self._ctrl_in_order and isinstance(speeds, list):
            self._ctrl_view[:] = speeds
        elif self._ctrl_in_order:
            self._d.ctrl[:] = np.reshape(speeds, -1)
        else:
            self._d.ctrl[self._act_idx] = np.reshape(speeds, (self._n, 2))

    def apply_action(self, action, lo, hi, normalized, wheel_limit, threshold):
        """An errand action (3n,) float64 into the wheel actuators (`kernels.apply_action`:
        clipped to [lo, hi], (v, omega) turned into wheel speeds when `normalized`). Returns
        1 if a courier asks for service (> threshold), 0 if none does, -1 (nothing written)
        if the action is not finite."""
        return kernels.apply_action(action, lo, hi, normalized, wheel_limit, threshold,
                                    self._ctrl_view, self._ctrl_index)

    def place_courier(self, k, x, y, yaw, forward=True):
        """Put courier k at (x, y) with heading yaw, at rest; recompute kinematics and sensors."""
        q = self._d.qpos
        q[self._qpos_idx[k]] = (x, y, self._z0, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        q[self._wheel_qpos_idx[k]] = 0.0
        self._d.qvel[self._root_dof_idx[k]] = 0.0
        self._d.qvel[self._wheel_dof_idx[k]] = 0.0
        self._d.ctrl[self._act_idx[k]] = 0.0
        if forward:
            self.forward()

    # -- the map ----------------------------------------------------------------------------------
    def office_map(self):
        """The office as plain Python data (lists, floats, strings): no MuJoCo objects."""
        obstacles = []
        for name, c, half in zip(self._static_names, self._box_center, self._box_half):
            obstacles.append({"name": name, "center": [float(c[0]), float(c[1])],
                              "half_size": [float(half[0]), float(half[1])]})
        w = self.world
        names = list(w.intersections)
        return {
            "name": w.name,
            "intersections": {k: [float(v[0]), float(v[1])] for k, v in w.intersections.items()},
            # hallway segments between intersections: the path planner's graph
            "hallways": [[names[a], names[b]] for a, b in w.hallways],
            "targets": {t: {"site": [float(v) for v in self._target_xy[i]],
                            "approach": [float(v) for v in w.approach[i]],
                            "errand": w.errands[w.target_errand[i]],
                            "label": w.labels[i], "map_label": w.map_labels[i],
                            "label_at": None if w.label_at[i] is None else list(w.label_at[i])}
                        for i, t in enumerate(w.targets)},
            "errands": list(w.errands),
            "items": list(w.items),
            "interior": [list(w.interior[0]), list(w.interior[1])],   # free floor's bounds
            "hallway_width": w.hallway_width,
            "block_length": w.block_length,
            "pitch": w.pitch,
            "default_start": w.default_start,
            "showcase_start": w.showcase_start,
            "robot_radius": self.robot_radius,
            "footprint_radius": self.footprint_radius,
            "axle_track": self.axle_track,
            "wheel_radius": self.wheel_radius,
            "wheel_speed_limit": self.wheel_speed_limit,
            "obstacles": obstacles,
        }


# ---------------------------------------------------------------------------------------------
class Errands(base.Task):
    """n couriers (1..3) running errands in a world. No courier interacts with another.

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
    and the C carried items are the world's: `Physics.office_map()` lists them, and the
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
    made new each step (never of MuJoCo's memory or of an earlier observation):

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
    closed target, a target's stock) three more entries follow `carrying`: `refused` (n, 5:
    why this step's service request at each target was refused, 0 none, 1 closed, 2 empty),
    `blocked_seen` (n, B: the blockers a courier perceives, within sensing range in line of
    sight) and `blocked_offset` (n, B, 2: their centres in the courier frame). A blocker
    standing in the office is a box of `obstacle_offset` and `free_distance`, and touching it
    is a contact. Without events the observation is as above.

    ## Cameras

        | name            | kind                                                              |
        |-----------------|-------------------------------------------------------------------|
        | top             | fixed, orthographic, straight down: the whole office (videos,     |
        |                 | Gymnasium's rgb_array)                                            |
        | courier{k}_track| behind and above courier k, turning with it (looks where it drives)|
        | courier{k}_ego  | courier k's own view: on its mast, looking ahead                  |
        | free (id -1)    | MuJoCo's free camera, framed by the model's <statistic>: the      |
        |                 | office from the south, 55 degrees down (the viewer's start view)     |

    ## Reward

    In [0, 1]: the mean over couriers of the fraction of its E errands done.

    ## Termination

    Discount 0.0 (episode ends) when every courier has done all its errands, only if
    `terminate_when_done`; otherwise (and always) the episode ends at the time limit with
    discount 1.0.

    ## dm-control's suite checks (tests/test_suite.py runs them)

    Every check of dm_control/suite/suite_test.py holds, with two stated exceptions:
    the action bounds are [-1, 1] only with `normalized_actions=True` (so the task is not
    tagged "benchmarking"); and `serviced`, `errands_done` and `carrying` are constant under
    random actions (they change only when a courier asks for service at a target), so the
    constant-elements check skips them.
    """

    def __init__(self, physics, start=None, start_yaw=None,
                 service_radius=_DEFAULT_SERVICE_RADIUS,
                 terminate_when_done=True, normalized_actions=False, random=None,
                 events=()):
        """Checks the settings against the office in `physics` (ValueError when bad)."""
        self._n = physics.n_couriers()
        if start is None:                                 # the world's default start
            start = physics.world.default_start
        events = parse_events(events, world=physics.world)
        # World events (hdca_mj.suite.events): None without any, and then nothing of them
        # is computed or observed.
        self._world = (world_events.World(events, list(physics.world.targets)) if events
                       else None)
        if self._world is not None and len(physics._blocker_mocap) != len(self._world.blockers):
            raise ValueError(f"events: {len(self._world.blockers)} hallway_blocked events "
                             f"but {len(physics._blocker_mocap)} blocker bodies in the model "
                             "(build it with get_model_and_assets(n_robots, world, events))")
        self._start = check_start(start, physics)         # None: drawn every episode
        if start_yaw is not None and (not _is_real(start_yaw) or not math.isfinite(start_yaw)):
            raise ValueError(f"start_yaw {start_yaw!r}: valid range is a finite angle in rad, "
                             "or None (random)")
        self._start_yaw = None if start_yaw is None else float(start_yaw)
        self._service_radius = _check_positive("service_radius", service_radius)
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
        ]))
        self._refused = np.zeros((n, nt))
        self._reset_errands()
        super().__init__(random=random)

    def _reset_errands(self):
        self._serviced[:] = 0.0
        self._errands_done[:] = 0.0
        self._carrying[:] = self._layout.initial_carrying
        self._reward = 0.0          # cached: errands change only when serviced
        self._all_done = False

    @property
    def n_robots(self):
        return self._n

    def action_spec(self, physics):
        return specs.BoundedArray(shape=self._action_shape, dtype=np.float64,
                                  minimum=self._action_min, maximum=self._action_max,
                                  name=self._action_names)

    def _random_start(self, physics):
        """A free hallway point, uniform over the office interior (rejection sampling)."""
        lo, hi = self._layout.interior
        while True:
            x, y = self.random.uniform(lo, hi)
            if physics.clearance_at([[x, y]])[0] >= _RANDOM_START_CLEARANCE:
                return float(x), float(y)

    def initialize_episode(self, physics):
        x, y = self._start if self._start is not None else self._random_start(physics)
        yaw = (self._start_yaw if self._start_yaw is not None
               else float(self.random.uniform(-math.pi, math.pi)))
        self.start_point, self.start_heading = (x, y), yaw
        for k in range(self._n):
            physics.place_courier(k, x, y, yaw, forward=False)
        self._reset_errands()
        if self._world is not None:
            self._world.reset()
            self._refused[:] = 0.0
            self._world.update_blockers(physics, 0.0)
        super().initialize_episode(physics)

    def _bad_action(self, action):
        return ValueError(f"action {action!r}: expected shape {self._action_shape} of finite "
                          f"numbers ({self._action_names})".replace("\n", " "))

    def before_step(self, action, physics):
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
        asked = physics.apply_action(array, self._action_min, self._action_max,
                                     self._normalized, self._wheel_limit, threshold)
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
        xy = physics.courier_poses()[:, :2]
        d = xy[:, None, :] - self._target_xy[None]
        near = (d[..., 0] ** 2 + d[..., 1] ** 2) <= self._service_radius ** 2
        hits = near & request[:, None] & (self._serviced == 0.0)
        now = physics.step_time()
        for k, i in zip(*np.nonzero(hits)):
            if self._world is not None:
                code = self._world.refusal(int(i), now)
                if code:
                    self._refused[k, i] = float(code)
                    continue
            self._serviced[k, i] = 1.0
            errand = self._layout.target_errand[i]
            self._errands_done[k, errand] = 1.0
            item = self._layout.errand_item[errand]
            effect, amount = self._layout.errand_effect[errand]
            if effect == "set":
                self._carrying[k, item] = amount
            else:
                self._carrying[k, item] += amount
        self._reward = float(self._errands_done.mean())
        self._all_done = bool(self._errands_done.all())

    def get_observation(self, physics):
        # One fresh array holds the whole observation: one record per courier (a structured
        # view, `self._row_dtype`), then the time; every entry is a view of it. Few NumPy
        # calls: each costs a microsecond or two (see Physics.observation_values).
        if self._world is None:
            flat = physics.observation_flat(_K_NEAREST, self._state)
        else:
            extra = self._state.tolist()
            static = physics.static_boxes()
            refused = self._refused.tolist()
            for k, (x, y, yaw) in enumerate(physics.courier_poses().tolist()):
                extra[k] += refused[k] + self._world.perceived(x, y, math.cos(yaw),
                                                               math.sin(yaw), static)
            flat = np.array(physics.observation_values(_K_NEAREST, extra=extra))
        rows = np.frombuffer(flat, self._row_dtype, self._n)
        names = self._row_dtype.names     # pose, wheel_speed, target_offset, ..., carrying
        observation = collections.OrderedDict(zip(names, map(rows.__getitem__, names)))
        observation["time"] = flat[-1:]
        return observation

    def after_step(self, physics):
        if self._world is not None:
            self._world.update_blockers(physics, physics.step_time())

    @property
    def world_events(self):
        """The declared world events (a tuple; empty without events)."""
        return () if self._world is None else self._world.events

    def get_reward(self, physics):
        return self._reward

    def get_termination(self, physics):
        if self._terminate_when_done and self._all_done:
            return 0.0
        return None
