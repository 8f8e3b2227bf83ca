"""The suite's per-tick observation geometry and action, compiled (numba).

`observe` computes the same numbers as `courier.Physics.observation_values` (pose, sensors,
the K nearest boxes, the free distance ahead and behind, the task's state, the time), to the
last bit: the same IEEE double operations in the same order, no fast-math, and Python's
`min`/`max` tie rules (`hdca_mj.util.pyfloat`). `observation_values` stays the readable
reference, and tests/test_suite.py checks the two agree bit for bit over random poses.

The static boxes are axis-aligned (lo x, lo y, hi x, hi y) rows; a courier's candidate
boxes are those of its cell of the world's grid (`sensing.Boxes.candidate_cells`,
`cells_within`), stored as flat index arrays: cell (i, j)'s candidates are
`index[start[i * ny + j]:start[i * ny + j + 1]]`, in the order of the Python lists. Outside
the grid (or at a NaN pose) every box is a candidate, as in the Python.

`apply_action` is `courier.Errands.before_step`'s action arithmetic (clip, normalized
(v, omega) to wheel speeds, the actuator write); `Errands.reference_action` is its readable
form, and tests/test_suite.py compares the two bit for bit.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from hdca_mj.util.pyfloat import py_max as _py_max, py_min as _py_min


@numba.njit(cache=True, nogil=True)
def _candidates(x, y, origin_x, origin_y, cell_inv, nx, ny, start, index, n_boxes, out):
    """The candidate boxes of the point's cell into `out`; returns their number."""
    fx = (x - origin_x) * cell_inv
    fy = (y - origin_y) * cell_inv
    if 0.0 <= fx < nx and 0.0 <= fy < ny:
        cell = int(fx) * ny + int(fy)
        n = 0
        for j in range(start[cell], start[cell + 1]):
            out[n] = index[j]
            n += 1
        return n
    for j in range(n_boxes):
        out[j] = j
    return n_boxes


@numba.njit(cache=True, nogil=True)
def _nearest_offsets(x, y, c, s, boxes, cand, n_cand, k, out, at):
    """`Physics._nearest_offsets` into out[at:at + 2k]: the offsets to the nearest points of
    the k nearest candidate boxes, nearest first (ties: lower box index first), in the frame
    of heading (c, s)."""
    d2 = np.empty(n_cand)
    ids = np.empty(n_cand, np.int64)
    dxs = np.empty(n_cand)
    dys = np.empty(n_cand)
    for j in range(n_cand):
        b = cand[j]
        lx, ly, hx, hy = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
        dx = lx - x if x < lx else (hx - x if x > hx else 0.0)
        dy = ly - y if y < ly else (hy - y if y > hy else 0.0)
        # Insertion by (squared distance, index): the order of Python's tuple sort.
        v = dx * dx + dy * dy
        i = j
        while i > 0 and (d2[i - 1] > v or (d2[i - 1] == v and ids[i - 1] > b)):
            d2[i], ids[i], dxs[i], dys[i] = d2[i - 1], ids[i - 1], dxs[i - 1], dys[i - 1]
            i -= 1
        d2[i], ids[i], dxs[i], dys[i] = v, b, dx, dy
    for j in range(min(k, n_cand)):
        dx, dy = dxs[j], dys[j]
        out[at + 2 * j] = dx * c + dy * s
        out[at + 2 * j + 1] = dy * c - dx * s
    return at + 2 * min(k, n_cand)


@numba.njit(cache=True, nogil=True)
def _rays_both_ways(x, y, ux, uy, boxes, cand, n_cand, r, limit):
    """`sensing.rays_both_ways` over the candidate boxes: (ahead, behind)."""
    ahead = behind = limit
    rr = r * r
    for j in range(n_cand):
        b = cand[j]
        lx, ly, hx, hy = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
        dx = lx - x if x < lx else (x - hx if x > hx else 0.0)
        dy = ly - y if y < ly else (y - hy if y > hy else 0.0)
        if dx * dx + dy * dy <= rr:
            return 0.0, 0.0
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
        for rect in range(2):
            if rect == 0:
                ax0, ay0, ax1, ay1 = lx - r, ly, hx + r, hy
            else:
                ax0, ay0, ax1, ay1 = lx, ly - r, hx, hy + r
            lo_f, hi_f, lo_b, hi_b, hit = 0.0, ahead, 0.0, behind, True
            for axis in range(2):
                if axis == 0:
                    p, u, lo, hi = x, ux, ax0, ax1
                else:
                    p, u, lo, hi = y, uy, ay0, ay1
                if u == 0.0:
                    if not lo <= p <= hi:
                        hit = False
                        break
                    continue
                a, bb = (lo - p) / u, (hi - p) / u
                if a > bb:
                    a, bb = bb, a
                lo_f, hi_f = _py_max(lo_f, a), _py_min(hi_f, bb)
                lo_b, hi_b = _py_max(lo_b, -bb), _py_min(hi_b, -a)
            if hit:
                if fwd and lo_f <= hi_f:
                    ahead = lo_f
                if bwd and lo_b <= hi_b:
                    behind = lo_b
        for corner in range(4):
            cx = lx if corner < 2 else hx
            cy = ly if corner % 2 == 0 else hy
            ox, oy = x - cx, y - cy
            bo = ox * ux + oy * uy
            disc = bo * bo - (ox * ox + oy * oy - rr)
            if disc >= 0.0:
                root = math.sqrt(disc)
                t = -bo - root
                if fwd and 0.0 <= t < ahead:
                    ahead = t
                t = bo - root
                if bwd and 0.0 <= t < behind:
                    behind = t
    return ahead, behind


@numba.njit(cache=True, nogil=True)
def observe(qpos, qpos_start, sensed, sensed_index, boxes, origin_x, origin_y, cell_inv, nx,
            ny, near_start, near_index, within_start, within_index, k, radius, limit, extra,
            time, out):
    """`Physics.observation_values(k, extra)` into `out` (a float64 array of its length)."""
    n_boxes = boxes.shape[0]
    cand = np.empty(n_boxes, np.int64)
    at = 0
    for kk in range(qpos_start.shape[0]):
        a = qpos_start[kk]
        x, y = qpos[a], qpos[a + 1]
        w, qx, qy, qz = qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6]
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        out[at], out[at + 1], out[at + 2] = x, y, yaw
        at += 3
        for j in range(sensed_index.shape[1]):
            out[at] = sensed[sensed_index[kk, j]]
            at += 1
        c, s = math.cos(yaw), math.sin(yaw)
        n = _candidates(x, y, origin_x, origin_y, cell_inv, nx, ny, near_start, near_index,
                        n_boxes, cand)
        at = _nearest_offsets(x, y, c, s, boxes, cand, n, k, out, at)
        n = _candidates(x, y, origin_x, origin_y, cell_inv, nx, ny, within_start,
                        within_index, n_boxes, cand)
        out[at], out[at + 1] = _rays_both_ways(x, y, c, s, boxes, cand, n, radius, limit)
        at += 2
        for j in range(extra.shape[1]):
            out[at] = extra[kk, j]
            at += 1
    out[at] = time
    return at + 1


def flat_cells(cells) -> tuple[np.ndarray, np.ndarray]:
    """(start, index) of per-cell box lists `cells[i][j]` (tuples ending in the box index)."""
    lists = [[box[-1] for box in cell] for column in cells for cell in column]
    start = np.zeros(len(lists) + 1, dtype=np.int64)
    start[1:] = np.cumsum([len(c) for c in lists])
    index = np.array([i for c in lists for i in c], dtype=np.int64)
    return start, index


@numba.njit(cache=True, nogil=True)
def apply_action(action, lo, hi, normalized, wheel_limit, threshold, ctrl, ctrl_index):
    """`courier.Errands.before_step`'s arithmetic on an action (3n,) of (left, right, service)
    per courier, or (v, omega, service) when `normalized`: each value clipped to [lo, hi]
    (`l if v < l else (h if v > h else v)`), the wheel speeds (rad/s; `wheel_limit` x
    (v - omega), (v + omega) when normalized) written to `ctrl[ctrl_index[2k]]` and
    `ctrl[ctrl_index[2k + 1]]`. Returns 1 if some courier's clipped service value exceeds
    `threshold`, else 0; -1, writing nothing, if some value of the action is not finite
    (NaN or infinite; finite values as large as 1e308 are clipped like any other)."""
    for i in range(action.shape[0]):
        if not math.isfinite(action[i]):
            return -1
    asked = 0
    for k in range(action.shape[0] // 3):
        a, b, c = 3 * k, 3 * k + 1, 3 * k + 2
        first = _clipped(action[a], lo[a], hi[a])       # left wheel, or v
        second = _clipped(action[b], lo[b], hi[b])      # right wheel, or omega
        if normalized:
            first, second = (wheel_limit * (first - second), wheel_limit * (first + second))
        ctrl[ctrl_index[2 * k]] = first
        ctrl[ctrl_index[2 * k + 1]] = second
        if _clipped(action[c], lo[c], hi[c]) > threshold:
            asked = 1
    return asked


@numba.njit(cache=True, nogil=True)
def _clipped(x, low, high):
    return low if x < low else (high if x > high else x)
