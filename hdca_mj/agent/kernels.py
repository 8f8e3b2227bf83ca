"""The agent's per-tick arithmetic, compiled (numba). Each kernel has a readable form, the
reference its test compares it with: to the last bit where the kernel does the same
operations in the same order, to a stated tolerance where it computes the same equations
another way (cheaper: invariants taken out of loops, sums in a plain loop), so its last bits
may differ:

  heading_command   `navigation.reference_heading_command` (tests/test_navigation.py, to
                    a tolerance: per obstacle, what does not change over the tick once)
  wheel_command     forward_speed, target_weight, the heading, wheel_speeds (same file,
                    to a tolerance: the heading's)
  segment_clear     `geometry.segment_clear`, the planner's line of sight (same file, bits)
  polyline_length   `navigation.route_length`, the re-planner's length of the route ahead
                    (same file, to a tolerance: a plain sum, not NumPy's pairwise one)
  perceive_targets  target distances and `cognition.update_ground` (tests/test_cognition.py,
                    bits)
  cognitive_step    `cognition.reference_step`: eqs. 1-3 and 5, the Euler step and the clip,
                    the products with sigma and the desire triggers included (same file, to
                    1e-12)
  next_hops         the planner's next hops under Floyd-Warshall's tie rule, at setup
                    (`navigation._shortest_paths_reference`; tests/test_bigworld.py, exact)

Ties and NaN in min/max are decided as Python's built-ins decide them
(`hdca_mj.util.pyfloat`); no fast-math.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from hdca_mj.util.pyfloat import py_max as _py_max, py_min as _py_min

# The layout of `heading_command`'s parameter array (`navigation.HeadingParams`' fields).
PARAMS = ("robot_radius", "repeller_window", "repeller_window_margin", "repeller_range",
          "attractor_strength", "heading_gain", "repeller_weight", "max_turn_rate")


@numba.njit(cache=True, nogil=True)
def heading_command(yaw, x0, y0, goal_x, goal_y, obstacles, params, dt, substeps,
                    target_weight):
    """The turn rate (rad/s) to hold for one control tick of `dt` s: the heading dynamics
    integrated from `yaw` in `substeps` (>= 2) Euler steps, obstacle points and waypoint
    held fixed in the world; the mean rate over the tick.

    Args:
      yaw: heading phi (rad, world).
      x0, y0: the courier's position (m, world); goal_x, goal_y: the attractor (m, world).
      obstacles: (K, 2) nearest obstacle points in the courier frame (m).
      params: the `PARAMS` values in that order.
      target_weight: |w_tar| in [0, 1].

    `navigation.reference_heading_command`'s dynamics (to rounding: its test), computed
    with what does not change over the tick taken out of the sub-steps. An obstacle point
    keeps its distance d_i as the heading turns, so dpsi_i, D_i and the window's
    cos(2 dpsi_i + sigma) are computed once; its bearing seen from phi is its bearing b_i
    seen from the measured yaw, less u = phi - yaw, so phi - psi_i = u - b_i (wrapped to
    (-pi, pi]) and cos(phi - psi_i) = (x cos u + y sin u) / r_i. A point at the courier's
    centre (r_i = 0: inside a box) repels with R_i = 0 and is left out. One more saving: the
    heading moves at most max_turn_rate * dt over the tick, so a point whose angular window
    stays below the cut (window argument < -4, W_i < 3e-4, where `turn_rate` skips it) for
    every heading within that reach adds nothing at any sub-step and is dropped once.
    """
    radius, h1, margin, d0 = params[0], params[1], params[2], params[3]
    strength, gain, w_obs, top = params[4], params[5], params[6], params[7]
    h = dt / substeps
    floor = radius * 1.001
    # cos(phi - psi_i) <= cos(max(0, |b_i| - reach)) for |phi - yaw| <= reach; the 1e-6
    # covers rounding. The window's cos(2 dpsi + sigma) is at most cos(sigma), so only a
    # point whose bound is below cos(sigma) - 4 / h1 can be dropped: one ahead of the
    # courier (x >= 0) never is.
    reach = top * dt
    droppable = math.cos(margin) - 4.0 / h1
    n = obstacles.shape[0]
    # Per kept point: x / d, y / d, bearing b_i, dpsi_i, cos(2 dpsi_i + sigma), D_i.
    point = np.empty((n, 6))
    kept = 0
    for i in range(n):
        x, y = obstacles[i, 0], obstacles[i, 1]
        r = math.sqrt(x * x + y * y)
        if r == 0.0:
            continue
        d = r if r > floor else floor
        dpsi = math.asin(radius / d)
        cut = math.cos(2.0 * dpsi + margin)
        b = math.atan2(y, x)
        if x < 0.0:
            bound = (r / d) * math.cos(_py_max(0.0, abs(b) - reach))
            if bound < droppable and h1 * (bound - cut) < -4.0 - 1e-6:
                continue
        row = point[kept]
        row[0], row[1], row[2], row[3], row[4] = x / d, y / d, b, dpsi, cut
        row[5] = math.exp(-(d - radius) / d0)
        kept += 1
    psi_tar = math.atan2(goal_y - y0, goal_x - x0)
    attract = -target_weight * strength
    phi = yaw
    for _ in range(substeps):
        delta_tar = phi - psi_tar
        sin_tar = math.sin(delta_tar)
        if math.cos(delta_tar) < 0.0:                 # behind: full strength
            sin_tar = math.copysign(1.0, sin_tar)
        f_tar = attract * sin_tar
        f_obs = 0.0
        u = phi - yaw
        cu, su = math.cos(u), math.sin(u)
        for i in range(kept):
            row = point[i]
            window_arg = h1 * (cu * row[0] + su * row[1] - row[4])
            if window_arg < -4.0:
                continue
            delta = u - row[2]                        # phi - psi_i
            if delta > math.pi:
                delta -= 2.0 * math.pi
            elif delta <= -math.pi:
                delta += 2.0 * math.pi
            dpsi = row[3]
            f_obs += ((delta / dpsi) * math.exp(1.0 - abs(delta) / dpsi)      # R_i
                      * (0.5 * (math.tanh(window_arg) + 1.0))                 # W_i
                      * row[5])                                               # D_i
        rate = gain * (f_tar + w_obs * f_obs)
        phi += h * _py_min(top, _py_max(-top, rate))
    return (phi - yaw) / dt


@numba.njit(cache=True, nogil=True)
def _bounded(x, bound):
    """x clipped to [-bound, bound]; NaN stays NaN (`cognition._bounded`)."""
    return bound if x > bound else (-bound if x < -bound else x)


@numba.njit(cache=True, nogil=True)
def cognitive_step(intentions, desires, ground, sigma, desire_k, drive_i, drive_d, self_i,
                   self_d, ground_k, dt, bound, persistence, eps):
    """One forward-Euler step of eqs. 1-3 and 5 in place, then the clip
    (`cognition.CognitiveSystem.step` gives the belief drives and the links that are zero
    in the office; this is the rest, per element, from the state before the step):

      I_a += dt (s_a I_a + PF_a sum_b sigma_ab I_b + sum_d k_ad t_ad D_d + beliefs_a + g_a G_a)
      D_d += dt (s_d D_d + drive_d),   PF_a = 1 - |I_a| / (sum_b |I_b| + eps)  (1 when off)

    `desire_k`: k t (T, D), element by element. sigma's diagonal is 0 (eq. 2 sums over
    b != a; `domain` and the learning rules keep it so)."""
    n, n_d = intentions.shape[0], desires.shape[0]
    total = 0.0
    for a in range(n):
        total += abs(intentions[a])
    total += eps
    rate = np.empty(n)
    for a in range(n):
        value = intentions[a]
        others = 0.0
        for b in range(n):
            others += sigma[a, b] * intentions[b]
        triggered = 0.0
        for d in range(n_d):
            triggered += desire_k[a, d] * desires[d]
        pf = (1.0 - abs(value) / total) if persistence else 1.0
        rate[a] = (self_i[a] * value + pf * others + triggered + drive_i[a]
                   + ground_k[a] * ground[a])
    for a in range(n):
        intentions[a] = _bounded(intentions[a] + dt * rate[a], bound)
    for d in range(n_d):
        value = desires[d]
        desires[d] = _bounded(value + dt * (self_d[d] * value + drive_d[d]), bound)


@numba.njit(cache=True, nogil=True)
def segment_clear(ax, ay, bx, by, boxes):
    """`hdca_mj.util.geometry.segment_clear` (the slab test) over the rows (lo x, lo y, hi x,
    hi y) of `boxes`, the same comparisons and divisions in the same order."""
    dx, dy = bx - ax, by - ay
    for i in range(boxes.shape[0]):
        t0, t1 = 0.0, 1.0
        for axis in range(2):
            p, d = (ax, dx) if axis == 0 else (ay, dy)
            lo, hi = boxes[i, axis], boxes[i, axis + 2]
            if d == 0.0:
                if not lo < p < hi:
                    t0, t1 = 1.0, 0.0
                    break
                continue
            u, w = (lo - p) / d, (hi - p) / d
            if u > w:
                u, w = w, u
            t0, t1 = _py_max(t0, u), _py_min(t1, w)
            if t0 >= t1:
                break
        if t0 < t1:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def perceive_targets(offsets, ground, dt, radius_of_perception, boost, decay_time,
                     distances):
    """The distance (m) to each target from its offset (T, 2), into `distances` (T,), and
    the ground concepts updated in place as `cognition.update_ground` does (the boost inside
    r_p, a linear fall to 0 outside it). (The caller's array: a new one returned to Python
    would cost more than the arithmetic.)"""
    fall = dt * boost / decay_time
    for a in range(offsets.shape[0]):
        x, y = offsets[a, 0], offsets[a, 1]
        r = math.sqrt(x * x + y * y)
        distances[a] = r
        ground[a] = boost if r <= radius_of_perception else _py_max(ground[a] - fall, 0.0)


@numba.njit(cache=True, nogil=True)
def wheel_command(yaw, x0, y0, goal_x, goal_y, obstacles, free, params, speed_params, dt,
                  substeps):
    """One tick of the reactive drive: the forward speed (`navigation.forward_speed`), the
    attractor's weight (`navigation.target_weight`), the turn rate (`heading_command`) and
    the differential drive (`navigation.wheel_speeds`), the same arithmetic as those.
    `free`: the free distance ahead and behind (m).
    `speed_params`: v_free, s_stop, tau, v_reverse (m/s, m, s, m/s), then the axle track,
    wheel radius and wheel speed limit (m, m, rad/s). Returns (left, right, v)."""
    v_free, stop, tau, reverse = (speed_params[0], speed_params[1], speed_params[2],
                                  speed_params[3])
    upper = _py_min(v_free, (free[0] - stop) / tau)
    room = (stop - free[1]) / tau
    if upper >= room:
        v = _py_max(upper, -reverse)
    else:
        v = _py_max(0.5 * (upper + room), -reverse)
    weight = _py_min(1.0, _py_max(0.0, v / v_free))
    omega = heading_command(yaw, x0, y0, goal_x, goal_y, obstacles, params, dt, substeps,
                            weight)
    half = 0.5 * omega * speed_params[4]
    lim = speed_params[6]
    left = _py_min(lim, _py_max(-lim, (v - half) / speed_params[5]))
    right = _py_min(lim, _py_max(-lim, (v + half) / speed_params[5]))
    return left, right, v


@numba.njit(cache=True, nogil=True)
def polyline_length(x, y, points):
    """`navigation.route_length` from (x, y) through the rows of `points` (n, 2): each
    segment's length, summed in order (to rounding: its test)."""
    total = 0.0
    ax, ay = x, y
    for i in range(points.shape[0]):
        bx, by = points[i, 0], points[i, 1]
        total += math.hypot(bx - ax, by - ay)
        ax, ay = bx, by
    return total


@numba.njit(cache=True, nogil=True)
def next_hops(dist, indptr, indices, lengths):
    """`navigation._shortest_paths`' next hops under Floyd-Warshall's tie rule from the
    all-pairs distances `dist` (n, n) and the blocks as a CSR adjacency (`indptr`,
    `indices`, `lengths`): per source i, the shortest-route DAG (blocks u -> v with
    dist[i, u] + length == dist[i, v]) in topological order (Kahn), m(i, v) the least over
    v's DAG predecessors u of -1 if u = i, else max(m(i, u), u), and the next hop v if
    m(i, v) = -1, else the next hop to m(i, v) (an ancestor of v, settled before it).
    -1 where unreachable; i on the diagonal."""
    n = dist.shape[0]
    nxt = np.full((n, n), -1, dtype=np.int64)
    m = np.empty(n, dtype=np.int64)
    waiting = np.empty(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    for i in range(n):
        row = dist[i]
        for v in range(n):
            m[v] = n
            waiting[v] = 0
        for u in range(n):
            if math.isinf(row[u]):
                continue
            for e in range(indptr[u], indptr[u + 1]):
                v = indices[e]
                if row[u] + lengths[e] == row[v]:
                    waiting[v] += 1
        nxt[i, i] = i
        queue[0] = i
        head, tail = 0, 1
        while head < tail:
            u = queue[head]
            head += 1
            if u != i:
                nxt[i, u] = u if m[u] == -1 else nxt[i, m[u]]
            via = -1 if u == i else max(m[u], u)
            for e in range(indptr[u], indptr[u + 1]):
                v = indices[e]
                if row[u] + lengths[e] == row[v]:
                    if via < m[v]:
                        m[v] = via
                    waiting[v] -= 1
                    if waiting[v] == 0:
                        queue[tail] = v
                        tail += 1
    return nxt
