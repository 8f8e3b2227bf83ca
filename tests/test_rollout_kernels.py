"""The rollout's compiled per-tick checks against their plain-Python forms."""
import math

import numpy as np

from hdca_mj import rollout_kernels as rk


def _cases(rng, n):
    action = rng.uniform(-20, 20, 3 * n)
    pose = rng.uniform(-10, 10, (n, 3))
    states = ()
    for _ in range(rng.integers(0, 3)):
        states += ((rng.uniform(-10, 10, 4), rng.uniform(-10, 10, 3)),)
    if rng.integers(0, 4) == 0:          # a strided view beside contiguous arrays
        states += ((rng.uniform(-10, 10, 8)[::2], rng.uniform(-10, 10, 3)),)
    return action, pose, states


def test_all_finite_matches_reference():
    rng = np.random.default_rng(0)
    seen = set()
    for trial in range(600):
        n = int(rng.integers(1, 4))
        action, pose, states = _cases(rng, n)
        spoil = trial % 4                  # 0: all finite; else NaN, inf or -inf somewhere
        if spoil:
            bad = (math.nan, math.inf, -math.inf)[spoil - 1]
            arrays = [action, pose.reshape(-1), *(a for pair in states for a in pair)]
            target = arrays[rng.integers(0, len(arrays))]
            target[rng.integers(0, target.size)] = bad
        states_arg = states or ((np.zeros(0), np.zeros(0)),)
        expected = rk.reference_finite(action, pose, states_arg)
        assert rk.all_finite(action, pose, states_arg) == expected
        seen.add(expected)
    assert seen == {True, False}


def test_all_finite_one_matches_reference():
    rng = np.random.default_rng(3)
    seen = set()
    for trial in range(600):
        n = int(rng.integers(1, 4))
        action, pose, _ = _cases(rng, n)
        pair = (rng.uniform(-10, 10, 4), rng.uniform(-10, 10, 8)[::1 + trial % 2])
        spoil = trial % 4
        if spoil:
            bad = (math.nan, math.inf, -math.inf)[spoil - 1]
            arrays = [action, pose.reshape(-1), *pair]
            target = arrays[rng.integers(0, len(arrays))]
            target[rng.integers(0, target.size)] = bad
        expected = rk.reference_finite(action, pose, (pair,))
        assert rk.all_finite_one(action, pose, *pair) == expected
        seen.add(expected)
    assert seen == {True, False}


def test_all_finite_on_views():
    # The observation's pose is a strided view of a structured record.
    rows = np.zeros(2, [("pose", np.float64, (3,)), ("other", np.float64, (5,))])
    rows["pose"] = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    none = ((np.zeros(0), np.zeros(0)),)
    assert rk.all_finite(np.zeros(6), rows["pose"], none)
    rows["pose"][1, 2] = math.nan
    assert not rk.all_finite(np.zeros(6), rows["pose"], none)


def test_clearances_match_reference_bit_for_bit():
    rng = np.random.default_rng(1)
    nears = set()
    for trial in range(600):
        n = int(rng.integers(1, 4))
        rows = np.zeros(n, [("pose", np.float64, (3,)),
                            ("obstacle_offset", np.float64, (6, 2))])
        rows["obstacle_offset"] = rng.uniform(-1.5, 1.5, (n, 6, 2))
        if trial % 5 == 0:
            rows["obstacle_offset"][rng.integers(0, n), 0, rng.integers(0, 2)] = math.nan
        offsets = rows["obstacle_offset"]
        least = rng.uniform(0.0, 1.0, n)
        if trial % 7 == 0:
            least[0] = math.nan
        fast, slow = least.copy(), least.tolist()
        footprint, below = 0.3, float(rng.uniform(0.0, 1.0))
        near = rk.clearances(offsets, footprint, fast, below)
        assert near == rk.reference_clearances(offsets, footprint, slow, below)
        assert fast.view(np.int64).tolist() == np.array(slow).view(np.int64).tolist()
        nears.add(near)
    assert nears == {True, False}
