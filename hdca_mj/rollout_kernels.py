"""The rollout's per-tick checks, compiled (numba): the arithmetic and comparisons of their
plain-Python forms (`reference_finite`, `reference_clearances` below, which stay the
readable reference; tests/test_rollout_kernels.py compares the two), in the same order and
with no fast-math.

Each check in Python converts the arrays it reads to lists and loops over them; a control
tick runs both after about 20 physics steps, when nothing of that code is in the caches, and
one compiled call over the arrays costs a third as much.
"""
from __future__ import annotations

import math

import numba
from numba import literal_unroll


@numba.njit(cache=True, nogil=True)
def _sum(values):
    total = 0.0
    for v in values:
        total += v
    return total


@numba.njit(cache=True, nogil=True)
def _action_pose_sum(action, pose):
    """The sum of the action's values plus the sum of the poses' (in that order)."""
    total = 0.0
    for v in action:
        total += v
    posed = 0.0
    for k in range(pose.shape[0]):
        for j in range(pose.shape[1]):
            posed += pose[k, j]
    return total + posed


@numba.njit(cache=True, nogil=True)
def all_finite(action, pose, states):
    """`reference_finite`: whether the action (3n,), the poses (n, 3) and the arrays of
    `states` (a tuple of pairs of 1-D arrays: each cognitive agent's intentions and
    desires) sum to a finite number (of bounded values, finite exactly when each of them
    is)."""
    total = _action_pose_sum(action, pose)
    for pair in literal_unroll(states):     # (the pairs' array types may differ)
        total += _sum(pair[0]) + _sum(pair[1])
    return math.isfinite(total)


@numba.njit(cache=True, nogil=True)
def all_finite_one(action, pose, intentions, desires):
    """`all_finite` of one cognitive agent's (intentions, desires), given as two arrays: a
    tuple argument is typed in Python at every call (about half a microsecond), arrays in C."""
    total = _action_pose_sum(action, pose)
    total += _sum(intentions) + _sum(desires)
    return math.isfinite(total)


@numba.njit(cache=True, nogil=True)
def clearances(obstacle_offset, footprint, least, check_below):
    """`reference_clearances`: each courier's clearance, the distance to its nearest obstacle
    point (`obstacle_offset[k, 0]`, (n, K, 2)) less `footprint`, kept in `least` (n,) where
    it is smaller or NaN (as np.minimum keeps a NaN). True if some clearance is not at least
    `check_below` (NaN included)."""
    near = False
    for k in range(obstacle_offset.shape[0]):
        x, y = obstacle_offset[k, 0, 0], obstacle_offset[k, 0, 1]
        c = math.sqrt(x * x + y * y) - footprint
        if c < least[k] or c != c:
            least[k] = c
        near = near or not c >= check_below
    return near


def reference_finite(action, pose, states) -> bool:
    """`all_finite` in plain Python."""
    total = sum(action.tolist()) + sum(pose.ravel().tolist())
    for intentions, desires in states:
        total += sum(intentions.tolist()) + sum(desires.tolist())
    return math.isfinite(total)


def reference_clearances(obstacle_offset, footprint, least, check_below) -> bool:
    """`clearances` in plain Python (`least` a list or array, updated in place)."""
    near = False
    for k, (x, y) in enumerate(obstacle_offset[:, 0].tolist()):
        c = math.sqrt(x * x + y * y) - footprint
        if c < least[k] or c != c:
            least[k] = c
        near = near or not c >= check_below
    return near
