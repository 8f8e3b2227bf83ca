"""Deliberative task sequencing alone: ordering, write-back, distance bias, minimal effort."""
import numpy as np

from hdca_mj.agent.deliberation import (DeliberationParams, candidates, deliberate,
                                        essentially_equal)

P = DeliberationParams(tie_margin=2.0, top_level=9.0, level_step=1.0, precluded_level=-10.0,
                       distance_weight=0.05)
R = np.zeros((4, 4))
R[2, 3] = R[3, 2] = 1.0   # tasks 2 and 3 are redundant


def test_candidates_are_remaining_tasks_with_positive_intention():
    i = np.array([5.0, -1.0, 3.0, 0.0])
    remaining = np.array([True, True, False, True])
    assert list(candidates(i, remaining)) == [0]


def test_essentially_equal_needs_two_options_within_the_margin():
    i = np.array([5.0, 3.5, 1.0, 0.5])
    assert essentially_equal(i, np.array([0, 1, 2]), 2.0)
    assert not essentially_equal(i, np.array([0, 2]), 2.0)
    assert not essentially_equal(i, np.array([0]), 2.0)


def test_without_rules_the_sequence_is_the_activation_order_written_back():
    i = np.array([5.0, 6.0, 4.0, 4.5])
    plan = deliberate(i, np.ones(4, bool), np.zeros(4, bool), R, None, False, False, P)
    assert plan.sequence == [1, 0, 3, 2] and plan.precluded == []
    np.testing.assert_allclose(i, [8.0, 9.0, 6.0, 7.0])   # earlier tasks higher


def test_minimal_effort_precludes_the_redundant_partner_of_a_done_task():
    i = np.array([5.0, 6.0, 4.0, -10.0])
    done = np.array([False, False, False, True])
    plan = deliberate(i, ~done, done, R, np.zeros(4), False, True, P)
    assert plan.precluded == [2] and 2 not in plan.sequence
    assert i[2] == P.precluded_level
    # Before either is done the rule changes nothing.
    i2 = np.array([5.0, 6.0, 4.0, 4.5])
    plan = deliberate(i2, np.ones(4, bool), np.zeros(4, bool), R, np.zeros(4), False, True, P)
    assert plan.precluded == [] and plan.sequence == [1, 0, 3, 2]


def test_distance_bias_reorders_near_equal_tasks_only():
    i = np.array([6.0, 5.8, 2.0, 1.0])
    far_first = np.array([30.0, 2.0, 1.0, 1.0])
    plan = deliberate(i.copy(), np.ones(4, bool), np.zeros(4, bool), R, far_first, True, False, P)
    assert plan.sequence[:2] == [1, 0]                    # 28 m closer outweighs 0.2
    assert plan.sequence[2:] == [2, 3]                    # 1 activation is not outweighed
