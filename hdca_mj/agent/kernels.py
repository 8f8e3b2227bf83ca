"""The agent's per-tick arithmetic, compiled (numba): each kernel gives its readable
Python form's numbers to the last bit (the same IEEE double operations in the same order, no
fast-math, Python's `min`/`max` tie rules from `hdca_mj.util.pyfloat`, and the same libm
functions: sin, cos, atan2, asin, exp, tanh are the C library's on both sides); the tests
compare each with its readable form as bit patterns, `euler_step` excepted:

  heading_command   `navigation.reference_heading_command` (tests/test_navigation.py)
  wheel_command     forward_speed, target_weight, the heading, wheel_speeds (same file)
  segment_clear     `geometry.segment_clear`, the planner's line of sight (same file)
  polyline_length   `navigation.route_length`, the re-planner's length of the route ahead
                    (np.hypot, NumPy's pairwise sum; same file)
  perceive_targets  target distances and `cognition.update_ground` (tests/test_cognition.py)
  perceive_serviced perceive_targets and the completed guard's count (same file)
  euler_step        `CognitiveSystem.step`'s per-element rates, Euler step and clip (its
                    matrix products stay NumPy's; `reference_step` is its test, to 1e-12)
  next_hops         the planner's next hops under Floyd-Warshall's tie rule, at setup
                    (`navigation._shortest_paths_reference`; tests/test_bigworld.py)

One function differs between the C library and CPython: `math.hypot`. CPython computes it
with its own algorithm (correctly rounded in almost every case) and numba's `math.hypot` is
the C library's, which differs in the last bit on about 0.3% of pairs. `hypot` below is
CPython's two-argument algorithm (Python 3.10 and 3.11, `vector_norm` in
Modules/mathmodule.c): scale by a power of two, square each part exactly by Veltkamp-Dekker
splitting, sum with compensation, take the square root, then one differential correction.
tests/test_navigation.py compares it with `math.hypot` of the running Python, as bit
patterns, on a million pairs.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from hdca_mj.util.pyfloat import py_max as _py_max, py_min as _py_min

_SPLIT = 134217729.0        # 2**27 + 1: Veltkamp's constant, splits a double into 26-bit halves

# The layout of `heading_command`'s parameter array (`navigation.HeadingParams`' fields).
PARAMS = ("robot_radius", "repeller_window", "repeller_window_margin", "repeller_range",
          "attractor_strength", "heading_gain", "repeller_weight", "max_turn_rate")


@numba.njit(cache=True, nogil=True)
def hypot(x, y):
    """CPython's `math.hypot(x, y)`, bit for bit (see the module's docstring)."""
    x, y = abs(x), abs(y)
    big = _py_max(_py_max(0.0, x), y)         # NaN never counts as the largest
    if math.isinf(big):
        return big
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if big == 0.0:
        return big
    _, exponent = math.frexp(big)
    if exponent < -1023:                      # subnormal: the unscaled form
        csum, frac = 1.0, 0.0
        for v in (x, y):
            v = v / big
            v = v * v
            old = csum
            csum += v
            frac += (old - csum) + v
        return big * math.sqrt(csum - 1.0 + frac)
    scale = math.ldexp(1.0, -exponent)
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    for v in (x, y):
        v *= scale                            # exact
        t = v * _SPLIT
        hi = t - (t - v)
        lo = v - hi                           # v = hi + lo, each half 26 bits
        v = hi * hi
        old = csum
        csum += v
        frac1 += (old - csum) + v
        v = 2.0 * hi * lo
        old = csum
        csum += v
        frac2 += (old - csum) + v
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    t = h * _SPLIT                            # the residual csum - h**2, exactly as above
    hi = t - (t - h)
    lo = h - hi
    v = -hi * hi
    old = csum
    csum += v
    frac1 += (old - csum) + v
    v = -2.0 * hi * lo
    old = csum
    csum += v
    frac2 += (old - csum) + v
    frac3 -= lo * lo
    v = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + v / (2.0 * h)) / scale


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

    `navigation.reference_heading_command`'s arithmetic, with one saving: the heading moves
    at most max_turn_rate * dt over the tick, so an obstacle point whose angular window
    stays below the cut (window argument < -4, W_i < 3e-4, where `turn_rate` skips it) for
    every heading within that reach adds nothing at any sub-step and is dropped once.
    """
    radius, h1, margin, d0 = params[0], params[1], params[2], params[3]
    strength, gain, w_obs, top = params[4], params[5], params[6], params[7]
    h = dt / substeps
    floor = radius * 1.001
    # cos(phi - psi_i) <= cos(max(0, |yaw - psi_i| - reach)) for |phi - yaw| <= reach; the
    # 1e-6 covers rounding. The window's cos(2 dpsi + sigma) is at most cos(sigma), so only
    # a point whose bound is below cos(sigma) - 4 / h1 can be dropped: one ahead of the
    # courier (x >= 0) never is.
    reach = top * dt
    droppable = math.cos(margin) - 4.0 / h1
    c, s = math.cos(yaw), math.sin(yaw)
    n = obstacles.shape[0]
    world = np.empty((n, 2))
    kept = 0
    for i in range(n):
        x, y = obstacles[i, 0], obstacles[i, 1]
        if x < 0.0:
            r = hypot(x, y)
            d = r if r > floor else floor
            bound = (r / d) * math.cos(_py_max(0.0, abs(math.atan2(y, x)) - reach))
            if (bound < droppable
                    and h1 * (bound - math.cos(2.0 * math.asin(radius / d) + margin))
                    < -4.0 - 1e-6):
                continue
        world[kept, 0] = c * x - s * y            # into the world frame
        world[kept, 1] = s * x + c * y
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
        c, s = math.cos(phi), math.sin(phi)
        for i in range(kept):
            wx, wy = world[i, 0], world[i, 1]
            x, y = c * wx + s * wy, -s * wx + c * wy  # seen from phi
            d = _py_max(hypot(x, y), floor)
            dpsi = math.asin(radius / d)
            window_arg = h1 * (x / d - math.cos(2.0 * dpsi + margin))
            if window_arg < -4.0:
                continue
            delta = -math.atan2(y, x)                 # phi - psi_i
            f_obs += ((delta / dpsi) * math.exp(1.0 - abs(delta) / dpsi)      # R_i
                      * (0.5 * (math.tanh(window_arg) + 1.0))                 # W_i
                      * math.exp(-(d - radius) / d0))                         # D_i
        rate = gain * (f_tar + w_obs * f_obs)
        phi += h * _py_min(top, _py_max(-top, rate))
    return (phi - yaw) / dt


@numba.njit(cache=True, nogil=True)
def _bounded(x, bound):
    """x clipped to [-bound, bound]; NaN stays NaN (`cognition._bounded`)."""
    return bound if x > bound else (-bound if x < -bound else x)


@numba.njit(cache=True, nogil=True)
def euler_step(intentions, desires, ground, sigma_i, desire_drive, drive_i, drive_d,
               self_i, self_d, ground_k, dt, bound, persistence, eps):
    """One forward-Euler step of eqs. 1-3 and 5 in place, then the clip
    (`cognition.CognitiveSystem.step` computes the two sums over other elements, sigma I and
    k t D, and the belief drives; this is the rest, per element, in its order):

      I_a += dt (s_a I_a + PF_a sum_b sigma_ab I_b + sum_d k_ad t_ad D_d + beliefs_a + g_a G_a)
      D_d += dt (s_d D_d + drive_d),   PF_a = 1 - |I_a| / (sum_b |I_b| + eps)  (1 when off)
    """
    total = 0.0
    for a in range(intentions.shape[0]):
        total += abs(intentions[a])
    total += eps
    for a in range(intentions.shape[0]):
        value = intentions[a]
        pf = (1.0 - abs(value) / total) if persistence else 1.0
        intentions[a] = _bounded(value + dt * (self_i[a] * value + pf * sigma_i[a]
                                               + desire_drive[a] + drive_i[a]
                                               + ground_k[a] * ground[a]), bound)
    for d in range(desires.shape[0]):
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
def perceive_serviced(offsets, serviced, ground, dt, radius_of_perception, boost,
                      decay_time, distances):
    """`perceive_targets`, then the number of targets whose `serviced` (T,) is above 0.5
    (NaN is not): the count with which `automaton.completed_guard` sees that nothing is
    new, in the same call."""
    perceive_targets(offsets, ground, dt, radius_of_perception, boost, decay_time,
                     distances)
    count = 0
    for a in range(serviced.shape[0]):
        if serviced[a] > 0.5:
            count += 1
    return count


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
def _block_sum(values, lo, n):
    """NumPy's float64 sum of values[lo:lo + n], n <= 128: a plain loop below 8 terms, else 8
    interleaved partial sums, combined pairwise, then the rest."""
    if n < 8:
        total = 0.0
        for i in range(lo, lo + n):
            total += values[i]
        return total
    r0, r1, r2, r3 = values[lo], values[lo + 1], values[lo + 2], values[lo + 3]
    r4, r5, r6, r7 = values[lo + 4], values[lo + 5], values[lo + 6], values[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += values[lo + i]
        r1 += values[lo + i + 1]
        r2 += values[lo + i + 2]
        r3 += values[lo + i + 3]
        r4 += values[lo + i + 4]
        r5 += values[lo + i + 5]
        r6 += values[lo + i + 6]
        r7 += values[lo + i + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        total += values[lo + i]
        i += 1
    return total


@numba.njit(cache=True, nogil=True)
def _pairwise_sum(values):
    """NumPy's float64 sum of `values` (its pairwise summation): above 128 terms, the sum of
    the two halves (the first rounded down to a multiple of 8), each summed the same way.
    That recursion is walked here with an explicit stack (numba's cache does not keep
    recursive functions)."""
    n = values.shape[0]
    if n <= 128:
        return _block_sum(values, 0, n)
    lo = np.empty(64, np.int64)       # each open range: start, length, its left half's sum
    size = np.empty(64, np.int64)
    left = np.empty(64)
    done_left = np.zeros(64, np.bool_)
    top = 0
    lo[0], size[0], done_left[0] = 0, n, False
    while True:
        if size[top] > 128:                    # open a range: its left half first
            half = size[top] // 2
            half -= half % 8
            lo[top + 1], size[top + 1], done_left[top + 1] = lo[top], half, False
            top += 1
            continue
        value = _block_sum(values, lo[top], size[top])
        while True:                            # hand the sum up to the enclosing range
            if top == 0:
                return value
            top -= 1
            if not done_left[top]:             # it was the left half: now the right half
                half = size[top] // 2
                half -= half % 8
                left[top], done_left[top] = value, True
                lo[top + 1], size[top + 1] = lo[top] + half, size[top] - half
                done_left[top + 1] = False
                top += 1
                break
            value = left[top] + value          # it was the right half: this range is summed


@numba.njit(cache=True, nogil=True)
def polyline_length(x, y, points):
    """`navigation.route_length` from (x, y) through the rows of `points` (n, 2): each
    segment's length by the C library's hypot (NumPy's `np.hypot`), summed as NumPy sums."""
    n = points.shape[0]
    lengths = np.empty(n)
    ax, ay = x, y
    for i in range(n):
        bx, by = points[i, 0], points[i, 1]
        lengths[i] = math.hypot(bx - ax, by - ay)
        ax, ay = bx, by
    return _pairwise_sum(lengths)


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
