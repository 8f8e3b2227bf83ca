"""Mechanism switches (hdca_mj/agent/mechanisms.py): each one turned off changes only its
own mechanism, shown term by term against `cognition.reference_step` and deliberation."""
import dataclasses

import numpy as np
import pytest

from hdca_mj.agent import cognition, load_domain, mechanisms
from hdca_mj.agent.cognition import CognitiveState, CognitiveSystem
from hdca_mj.agent.deliberation import DeliberationParams, deliberate, essentially_equal
from hdca_mj.agent.domain import DomainError
from hdca_mj.agent.learning import coefficients_for, learned_dict
from hdca_mj.agent.mechanisms import Mechanisms

DT, EPS = 0.1, 1e-6


@pytest.fixture(scope="module")
def domain():
    return load_domain()


def mid_state(domain, seed=0):
    """Activations well inside [-10, 10], so that one step clips nothing."""
    rng = np.random.default_rng(seed)
    n_t, n_d = len(domain.tasks), len(domain.desires)
    beliefs = np.array([10.0, -10.0, -10.0, 10.0, -10.0])[:n_t]
    return CognitiveState(intentions=rng.uniform(-4, 6, n_t), desires=rng.uniform(1, 6, n_d),
                          beliefs=beliefs, beliefs_bar=-beliefs,
                          ground=rng.uniform(0.5, 5, n_t))


def step_with(domain, state, mode, **off):
    k = mechanisms.apply(domain.coefficients.copy(), Mechanisms(**off))
    ref = cognition.reference_step(state, k, DT, EPS, mode)
    fast = state.copy()
    CognitiveSystem(k, DT, EPS).step(fast, mode)
    np.testing.assert_allclose(fast.intentions, ref.intentions, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fast.desires, ref.desires, rtol=1e-12, atol=1e-12)
    return ref


def test_defaults_are_all_on_and_change_nothing(domain):
    for kind in domain.agents.values():
        assert kind.mechanisms == Mechanisms(intention_desire=False)   # off in the file
    k = mechanisms.apply(domain.coefficients.copy(), Mechanisms())
    for f in dataclasses.fields(k):
        np.testing.assert_array_equal(getattr(k, f.name), getattr(domain.coefficients, f.name))


def test_persistence_factor_off_makes_the_coefficient_on_Ib_sigma(domain):
    state, mode = mid_state(domain), 1
    on = step_with(domain, state, mode)
    off = step_with(domain, state, mode, persistence_factor=False)
    i = state.intentions
    sigma = domain.coefficients.sigma
    pf = 1.0 - np.abs(i) / (np.abs(i).sum() + EPS)
    # off - on = dt * (1 - PF(I_a)) * sum_b sigma_ab I_b: the PF factor and nothing else.
    np.testing.assert_allclose(off.intentions - on.intentions, DT * (1 - pf) * (sigma @ i),
                               atol=1e-12)
    np.testing.assert_array_equal(off.desires, on.desires)


def test_commitment_off_removes_only_the_modes_own_self_term(domain):
    state, mode = mid_state(domain), 2
    on = step_with(domain, state, mode)
    off = step_with(domain, state, mode, commitment=False)
    diff = on.intentions - off.intentions
    c = domain.coefficients.commitment
    assert diff[mode] == pytest.approx(DT * c[mode] * state.intentions[mode], abs=1e-12)
    assert diff[mode] != 0
    np.testing.assert_allclose(np.delete(diff, mode), 0.0, atol=1e-12)
    np.testing.assert_array_equal(off.desires, on.desires)


def test_ground_intention_off_removes_only_the_proximity_term(domain):
    state = mid_state(domain)
    on = step_with(domain, state, 0)
    off = step_with(domain, state, 0, ground_intention=False)
    np.testing.assert_allclose(on.intentions - off.intentions,
                               DT * domain.coefficients.ground * state.ground, atol=1e-12)
    np.testing.assert_array_equal(off.desires, on.desires)


def test_desire_drive_off_holds_desires_and_leaves_intentions_alone(domain):
    state = mid_state(domain)
    on = step_with(domain, state, 0)
    off = step_with(domain, state, 0, desire_drive=False)
    np.testing.assert_array_equal(off.desires, state.desires)       # dD/dt = 0
    assert not np.allclose(on.desires, state.desires)                # it moves when on
    np.testing.assert_allclose(off.intentions, on.intentions, atol=1e-12)


P = DeliberationParams(tie_margin=2.0, top_level=9.0, level_step=1.0, precluded_level=-10.0,
                       distance_weight=0.05)
R = np.zeros((4, 4))
R[2, 3] = R[3, 2] = 1.0


def test_tie_break_by_task_order_changes_only_exact_ties():
    prio = np.array([1.0, 2.0, 3.0, 4.0])
    tied = np.array([10.0, 10.0, 5.0, 5.0])                          # clipped at the bound
    by_prio = deliberate(tied.copy(), np.ones(4, bool), np.zeros(4, bool), R, None, False,
                         False, P, prio)
    by_order = deliberate(tied.copy(), np.ones(4, bool), np.zeros(4, bool), R, None, False,
                          False, P, None)
    assert by_prio.sequence == [1, 0, 3, 2] and by_order.sequence == [0, 1, 2, 3]
    assert by_prio.tie_break_decided and by_order.tie_break_decided
    distinct = np.array([6.0, 7.0, 5.0, 4.0])
    a = deliberate(distinct.copy(), np.ones(4, bool), np.zeros(4, bool), R, None, False,
                   False, P, prio)
    b = deliberate(distinct.copy(), np.ones(4, bool), np.zeros(4, bool), R, None, False,
                   False, P, None)
    assert a.sequence == b.sequence == [1, 0, 2, 3] and not a.tie_break_decided


def test_tie_margin_zero_deliberates_only_on_exact_ties():
    options = np.array([0, 1])
    assert essentially_equal(np.array([5.0, 5.0]), options, 0.0)
    assert not essentially_equal(np.array([5.0, 4.999]), options, 0.0)
    assert essentially_equal(np.array([5.0, 4.999]), options, 2.0)
    assert not essentially_equal(np.array([9.0, 7.0]), options, 2.0)  # exactly the margin


def test_distance_bias_off_gives_no_distance_term():
    i = np.array([6.0, 5.8, 2.0, 1.0])
    d = np.array([30.0, 2.0, 1.0, 1.0])
    on = deliberate(i.copy(), np.ones(4, bool), np.zeros(4, bool), R, d, True, False, P)
    off = deliberate(i.copy(), np.ones(4, bool), np.zeros(4, bool), R, d, False, False, P)
    assert off.sequence == [0, 1, 2, 3] and on.sequence == [1, 0, 2, 3]
    assert all(off.distance_terms[a] == 0 and off.utilities[a] == i[a] for a in range(4))
    assert on.distance_terms[0] == pytest.approx(1.5)
    assert on.utilities[0] == pytest.approx(6.0 - 1.5)


def test_minimal_effort_off_precludes_nothing():
    i = np.array([5.0, 6.0, 4.0, -10.0])
    done = np.array([False, False, False, True])
    on = deliberate(i.copy(), ~done, done, R, None, False, True, P)
    off = deliberate(i.copy(), ~done, done, R, None, False, False, P)
    assert on.precluded == [2] and off.precluded == [] and 2 in off.sequence


def test_learning_switches_use_only_the_learned_parts_named(domain):
    k = domain.coefficients.copy()
    k.sigma = k.sigma + 0.003 * (1 - np.eye(len(k.sigma)))
    k.belief = k.belief * 2.0
    k.belief_bar = k.belief_bar * 2.0
    learned = learned_dict(domain, k, ["hebbian", "bi"], {})
    base = dataclasses.replace(domain.agent("AL"))
    heb = coefficients_for(domain, dataclasses.replace(base, learning=("hebbian",)), learned)
    bi = coefficients_for(domain, dataclasses.replace(base, learning=("bi",)), learned)
    np.testing.assert_allclose(heb.sigma, k.sigma)
    np.testing.assert_array_equal(heb.belief, domain.coefficients.belief)
    np.testing.assert_array_equal(bi.sigma, domain.coefficients.sigma)
    np.testing.assert_allclose(bi.belief, k.belief)


def test_agent_kind_overrides_and_agent_applies_them(domain):
    from hdca_mj.agent import HDCAAgent
    from hdca_mj.suite import courier
    world_map = courier.Physics.from_xml_string(*courier.get_model_and_assets(1)).world_map
    d = load_domain(overrides={"agents": {"AR": {"mechanisms": {
        "commitment": False, "tie_break": "task_order", "tie_margin": 0.0}}}})
    kind = d.agent("AR")
    assert kind.mechanisms.off() == ["commitment", "intention_desire", "tie_break", "tie_margin"]
    assert d.agent("ANR").mechanisms == Mechanisms(intention_desire=False)
    agent = HDCAAgent(d, kind, world_map())
    assert not agent.coefficients.commitment.any() and d.coefficients.commitment.any()
    assert agent.deliberation.tie_margin == 0.0 and agent._priorities is None
    d2 = load_domain(overrides={"mechanisms": {"ground_intention": False}})
    assert all(not k.mechanisms.ground_intention for k in d2.agents.values())


@pytest.mark.parametrize("over, field", [
    ({"mechanisms": {"commitmnt": False}}, "mechanisms.commitmnt"),
    ({"mechanisms": {"commitment": 0}}, "mechanisms.commitment"),
    ({"mechanisms": {"tie_break": "random"}}, "mechanisms.tie_break"),
    ({"agents": {"AL": {"mechanisms": {"tie_margin": -1}}}}, "agents.AL.mechanisms.tie_margin"),
    ({"agents": {"AL": {"mechanisms": {"hebbian": False}}}}, "agents.AL.mechanisms.hebbian"),
])
def test_bad_switches_fail_naming_the_field(over, field):
    with pytest.raises(DomainError) as e:
        load_domain(overrides=over)
    assert field in str(e.value) and "\n" not in str(e.value)


def test_graded_ground_is_off_by_default_and_off_zeroes_its_links(domain):
    assert not Mechanisms().graded_ground
    assert all(not kind.mechanisms.graded_ground for kind in domain.agents.values())
    k = domain.coefficients.copy()
    k.graded = np.ones_like(k.graded)
    assert not np.any(mechanisms.apply(k.copy(), Mechanisms()).graded)
    np.testing.assert_array_equal(
        mechanisms.apply(k.copy(), Mechanisms(graded_ground=True)).graded, k.graded)
    on = load_domain(overrides={"agents": {"AL": {"mechanisms": {"graded_ground": True}}}})
    assert on.agent("AL").mechanisms.graded_ground and not on.agent("AR").mechanisms.graded_ground
    assert on.param("graded_ground", "length_scale") == 6.0


def test_graded_links_reach_only_a_kind_with_the_switch_on(domain):
    on = load_domain(overrides={"agents": {"AL": {"mechanisms": {"graded_ground": True}}}})
    learned = learned_dict(on, on.coefficients, ["hebbian", "bi"], {},
                           graded=np.full((5, 5), 0.01))
    assert np.all(coefficients_for(on, on.agent("AL"), learned).graded == 0.01)
    assert not np.any(coefficients_for(domain, domain.agent("AL"), learned).graded)


def test_minimal_effort_always_drops_a_served_sets_task_without_deliberation(domain):
    """The second pen task as the only candidate left: off (the paper's), AR does it; on,
    AR precludes it and finishes; ANR (no minimal-effort rule) does it either way."""
    from hdca_mj.agent import HDCAAgent
    from hdca_mj.agent.automaton import FINISHED
    from hdca_mj.suite import courier
    world_map = courier.Physics.from_xml_string(*courier.get_model_and_assets(1)).world_map()
    tasks = domain.tasks
    sc, ao = tasks.index("GetPensFromSC"), tasks.index("GetPensFromAO")
    assert domain.coefficients.redundancy[sc, ao] == 1
    assert Mechanisms().minimal_effort_always is False
    for always in (False, True):
        d = load_domain(overrides={"mechanisms": {"minimal_effort_always": always}})
        for kind in ("AR", "ANR"):
            agent = HDCAAgent(d, d.agent(kind), world_map)
            agent.state.beliefs[:] = 10.0                 # every task done but AO's
            agent.state.beliefs[ao] = -10.0
            agent.state.beliefs_bar[:] = -agent.state.beliefs
            agent.state.intentions[:] = -10.0
            agent.state.intentions[ao] = 5.0
            agent._select("completed")
            last = agent.transitions[-1]
            assert not last.deliberated
            if always and kind == "AR":
                assert agent.mode == FINISHED and last.precluded == ["GetPensFromAO"]
                assert agent.state.intentions[ao] == d.param("deliberation", "precluded_level")
                assert last.to_dict()["precluded"] == ["GetPensFromAO"]
            else:
                assert agent.mode == ao and last.precluded is None
                assert "precluded" not in last.to_dict()
