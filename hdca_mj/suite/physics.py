"""The `Physics` of a courier world: the only code that knows MJCF names.

dm-control's pattern: a `mujoco.Physics` subclass whose accessors turn named MuJoCo objects
(the couriers' joints, wheels, actuators, proximity sensors, the static boxes, the world
events' blockers) into arrays. What the task observes is assembled by the task
(`hdca_mj.suite.task`); what the sensors see of the boxes is `hdca_mj.suite.sensing`.
"""
from __future__ import annotations

import logging
import math
import operator
import warnings

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.rl import control

from hdca_mj.suite import events as world_events
from hdca_mj.suite import sensing
from hdca_mj.suite import world as world_module
from hdca_mj.suite.world import WorldError

MAX_ROBOTS = world_module.MAX_ROBOTS


def quat_yaw(w, x, y, z):
    """Heading (rad, in (-pi, pi]) of the unit quaternion (w, x, y, z): its rotation of the x
    axis, projected on the floor."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


_WORLDS: dict = {}   # the manifest text of a model -> its World


def _world_of(m):
    """The `World` a compiled model was built for: its manifest, carried as the custom text
    element `world.TEXT_NAME` (so a copied or reloaded Physics knows it too)."""
    i = mj.mj_name2id(m, mj.mjtObj.mjOBJ_TEXT, world_module.TEXT_NAME)
    if i < 0:
        raise WorldError(f"model: no custom text {world_module.TEXT_NAME!r}: build the MJCF "
                         "with hdca_mj.suite.world.build_mjcf (or courier.get_model_and_assets)")
    adr, size = int(m.text_adr[i]), int(m.text_size[i])
    text = bytes(m.text_data[adr:adr + size - 1]).decode()
    w = _WORLDS.get(text)
    if w is None:
        w = _WORLDS[text] = world_module.world_from_json(text)
    return w


class Physics(mujoco.Physics):
    """Physics of a courier world: the only code that knows MJCF names.

    Accessors of the couriers' state and commands, of the world's static geometry and map.
    All accessors return fresh NumPy arrays with a leading courier axis n (world frame: x east,
    y north; courier frame: x forward, y left). What the sensors see of the boxes is
    `self.boxes` (`hdca_mj.suite.sensing.Boxes`).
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
                raise KeyError(f"world model has no {objtype.name} {name!r}")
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
        self._root_dof_start = [int(i) for i in m.jnt_dofadr[roots]]
        self._qpos_start_array = np.array(self._qpos_start, dtype=np.int64)
        self._sensed_index = np.array(
            [[*self._wheel_sensor_idx[k].tolist(), *self._to_target_idx[k].ravel().tolist()]
             for k in ks], dtype=np.int64).reshape(n, -1)
        self._observation_buffers = (self._qpos_view, self._qpos_start_array, self._sensor_view,
                                     self._sensed_index)
        self._z0 = float(m.body_pos[oid(B, "courier0"), 2])

        # Static geoms (all boxes) and who owns each geom.
        names = [mj.mj_id2name(m, G, i) or "" for i in range(m.ngeom)]
        self._static_ids = np.array([i for i, nm in enumerate(names)
                                     if world_module.is_static(nm)], dtype=int)
        self._static_names = tuple(names[i] for i in self._static_ids)
        if np.any(m.geom_type[self._static_ids] != mj.mjtGeom.mjGEOM_BOX):
            raise ValueError("world model: every block, wall and obstacle must be a box")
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
        # contact like a wall's; standing in the world they are boxes of the observation.
        self._blocker_mocap = []
        for g, nm in enumerate(names):
            if nm.startswith("event_blocker"):
                self._static_mask[g] = True
                self._blocker_mocap.append(int(m.body_mocapid[m.geom_bodyid[g]]))

        # Static poses from kinematics on scratch data (static geoms never move).
        scratch = mj.MjData(m)
        mj.mj_kinematics(m, scratch)
        box_center = scratch.geom_xpos[self._static_ids, :2].copy()          # (M, 2)
        box_rot = scratch.geom_xmat[self._static_ids].reshape(-1, 3, 3)[:, :2, :2].copy()
        box_half = m.geom_size[self._static_ids, :2].copy()                  # (M, 2)
        target_sites = [oid(mj.mjtObj.mjOBJ_SITE, f"target_{t}") for t in targets]
        self._target_xy = scratch.site_xpos[target_sites, :2].copy()               # (T, 2)

        # Robot constants, read from the model.
        self.robot_radius = float(m.geom_size[oid(G, "courier0_chassis"), 0])
        self.wheel_radius = float(m.geom_size[oid(G, "courier0_left_wheel"), 0])
        self.axle_track = float(m.body_pos[oid(B, "courier0_left_wheel"), 1]
                                - m.body_pos[oid(B, "courier0_right_wheel"), 1])
        self.wheel_speed_limit = float(m.actuator_ctrlrange[oid(A, "courier0_left"), 1])
        # The courier's footprint: the circle about its centre that holds every geom that can
        # touch the world (the wheel spheres stick out beyond the chassis).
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
        self.boxes = sensing.Boxes(box_center, box_rot, box_half, reach)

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
        return np.array([(q[a], q[a + 1], quat_yaw(*q[a + 3:a + 7])) for a in self._qpos_start])

    def courier_velocities(self):
        """(n, 2) planar velocity of each courier's body origin in the world frame, m/s (the
        free joint's linear velocity)."""
        v = self._d.qvel.tolist()
        return [(v[a], v[a + 1]) for a in self._root_dof_start]

    def wheel_speeds(self):
        """(n, 2) [left, right] wheel joint speeds, rad/s (positive drives forward)."""
        return self._sensor_view.take(self._wheel_sensor_idx)

    def target_offsets(self):
        """(n, T, 2) each target site in each courier's frame (proximity sensors), metres."""
        return self._sensor_view.take(self._to_target_idx)

    def step_time(self):
        """Simulated time from the number of physics steps taken (MuJoCo's `time` adds the
        timestep at every step, so it drifts: 33.19999999999853 for 33.2)."""
        steps = round(self._d.time / self._timestep)
        t = self._step_times.get(steps)
        if t is None:
            t = self._step_times[steps] = round(steps * self._timestep, 9)
        return t

    def set_event_blockers(self, boxes):
        """Places blocker b (world events) on the box (lo x, lo y, hi x, hi y) boxes[b], or
        parks it outside the world where boxes[b] is None. Blockers standing in the world
        are boxes of `free_distance` and `obstacle_offset` from now on (the nearest-box
        order: after every static box)."""
        if len(boxes) != len(self._blocker_mocap):
            raise ValueError(f"{len(boxes)} blocker boxes for {len(self._blocker_mocap)} "
                             "blockers")
        m = len(self._static_ids)
        self.boxes.event_boxes = []
        for i, (mocap, box) in enumerate(zip(self._blocker_mocap, boxes)):
            z = float(self._d.mocap_pos[mocap, 2])
            if box is None:
                self._d.mocap_pos[mocap] = (world_events.PARK[0] - 2 * i,
                                            world_events.PARK[1], z)
                continue
            lx, ly, hx, hy = box
            self._d.mocap_pos[mocap] = ((lx + hx) / 2, (ly + hy) / 2, z)
            self.boxes.event_boxes.append((lx, ly, hx, hy, m + i))

    def n_blockers(self):
        """Number of world-event blocker bodies in the model (one per hallway_blocked event)."""
        return len(self._blocker_mocap)

    def static_boxes(self):
        """The static boxes as (lo x, lo y, hi x, hi y, index) tuples (axis-aligned)."""
        return self.boxes.tuples

    def obstacle_offsets(self, k_nearest=6):
        """(n, K, 2) nearest points of the K nearest static geoms, courier frame, nearest first.

        Static geoms are the blocks, walls and obstacles (boxes); K is at most their number. A
        point inside a box is its own nearest point (offset 0). Equally near boxes come in
        `world_map` order. The same numbers as the observation's `obstacle_offset`.
        """
        k = min(k_nearest, len(self._static_ids))          # K > the boxes: all of them
        rows = []
        for x, y, yaw in self.courier_poses().tolist():
            rows.append(self.boxes.nearest_offsets(x, y, math.cos(yaw), math.sin(yaw), k))
        return np.array(rows).reshape(self._n, k, 2)

    def observation_buffers(self):
        """(qpos, qpos_start (n,), sensordata, sensed_index (n, 2 + 2T)): views of MuJoCo's
        state buffers and where each courier's values are, for the compiled observation
        (`kernels.observe`): qpos[qpos_start[k]:+7] is courier k's free joint, and
        sensordata[sensed_index[k]] its wheel speeds and target offsets."""
        return self._observation_buffers

    def sensed_values(self, k, sensed):
        """Courier k's [left, right wheel speed, T x (target offset x, y)] from a list of
        sensordata values."""
        return self._sensed_getters[k](sensed)

    def state_lists(self):
        """(qpos, sensordata) as Python lists, and each courier's qpos start: the scalar
        observation's inputs."""
        return self._qpos_view.tolist(), self._sensor_view.tolist(), self._qpos_start

    def ctrl_buffers(self):
        """(ctrl, ctrl_index (2n,)): MuJoCo's control buffer and where courier k's left and
        right wheel commands go (ctrl[ctrl_index[2k]], ctrl[ctrl_index[2k + 1]])."""
        return self._ctrl_view, self._ctrl_index

    def target_positions(self):
        """(T, 2) target site positions in the world frame, canonical order."""
        return self._target_xy.copy()

    def clearance_at(self, points):
        """(P,) distance from a courier's footprint circle (`footprint_radius`, wheels
        included) at each (x, y) point to any static geom, m."""
        return self.boxes.clearance_at(points)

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

    def courier_contacts(self):
        """(n,) number of contacts between each courier and the other couriers."""
        ncon = self._d.ncon
        if ncon == 0 or self._n < 2:
            return np.zeros(self._n, dtype=int)
        owner = self._geom_owner[self._d.contact.geom[:ncon]]              # (ncon, 2)
        pairs = owner[(owner[:, 0] >= 0) & (owner[:, 1] >= 0) & (owner[:, 0] != owner[:, 1])]
        return np.bincount(pairs.ravel(), minlength=self._n)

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

    def park_courier(self, k):
        """Takes courier k off the floor: at rest 50 m above a point outside the world
        (events.PARK), out of every other courier's way and sensing range (a courier that is
        done in a multi-agent environment). Call it every step to hold it there."""
        x, y = world_events.PARK
        self.place_courier(k, x - 2.0 * k, y + 10.0, 0.0, forward=False)
        self._d.qpos[self._qpos_idx[k][2]] = 50.0

    # -- the map ----------------------------------------------------------------------------------
    def world_map(self):
        """The world as plain Python data (lists, floats, strings): no MuJoCo objects."""
        obstacles = []
        for name, c, half in zip(self._static_names, self.boxes.center, self.boxes.half):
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

    def office_map(self):
        """Deprecated name of `world_map` (it serves every world, not only the office)."""
        warnings.warn("Physics.office_map() is deprecated: use Physics.world_map()",
                      DeprecationWarning, stacklevel=2)
        return self.world_map()
