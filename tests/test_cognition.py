"""The vectorised cognitive step against a slow, term-by-term reference of the paper's
equations, and the learning rules (eqs. 4, 6) on their own."""
import numpy as np
import pytest

from hdca_mj.agent import cognition, learning, load_domain
from hdca_mj.agent.cognition import CognitiveState, CognitiveSystem


@pytest.fixture(scope="module")
def domain():
    return load_domain()


def random_coefficients(domain, rng):
    """The domain's connection structure with random magnitudes (signs kept)."""
    k = domain.coefficients.copy()
    for name in ("intention_self", "commitment", "sigma", "desire", "belief", "belief_bar",
                 "ground", "desire_self", "belief_bar_desire"):
        arr = getattr(k, name)
        arr *= rng.uniform(0.2, 5.0, size=arr.shape)
    # Hebbian learning may make sigma of any sign; BI learning scales redundant links.
    k.sigma += rng.normal(0, 0.05, size=k.sigma.shape) * (1 - np.eye(len(k.sigma)))
    k.belief *= np.where(k.redundancy > 0, rng.uniform(1, 50, size=k.belief.shape), 1.0)
    return k


def random_state(domain, rng):
    n_t, n_d = len(domain.tasks), len(domain.desires)
    beliefs = np.where(rng.random(n_t) < 0.4, 10.0, -10.0)
    return CognitiveState(intentions=rng.uniform(-10, 10, n_t),
                          desires=rng.uniform(-10, 10, n_d), beliefs=beliefs,
                          beliefs_bar=-beliefs, ground=rng.uniform(0, 5, n_t))


@pytest.mark.parametrize("graded_on", [False, True])
@pytest.mark.parametrize("seed", range(25))
def test_vectorised_step_equals_reference(domain, seed, graded_on):
    """With the graded_ground extension on (random links h, random graded concepts) too."""
    rng = np.random.default_rng(seed)
    k = random_coefficients(domain, rng)
    state = random_state(domain, rng)
    mode = int(rng.integers(-1, len(domain.tasks)))
    graded = None
    if graded_on:
        k.graded = rng.normal(0, 0.3, k.graded.shape)
        graded = cognition.graded_ground(rng.uniform(0, 25, len(domain.tasks)), 5.0, 6.0)
    expected = cognition.reference_step(state, k, 0.05, 1e-6, mode, graded)
    cached = state.copy()
    CognitiveSystem(k, 0.05, 1e-6).step(cached, mode, graded)
    for got in (cached,):
        np.testing.assert_allclose(got.intentions, expected.intentions, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got.desires, expected.desires, rtol=1e-12, atol=1e-12)
        assert np.all(np.abs(got.intentions) <= 10) and np.all(np.abs(got.desires) <= 10)


def _plain_step(state, k, dt, eps, mode):
    """The cognitive step in plain floats, NumPy's `@` for the sums over other elements: the
    form `kernels.euler_step` (and `.dot` for the products) replaced. Returns (I, D)."""
    bracket = cognition.belief_factor(k, state.beliefs_bar)
    drive_i = ((k.belief * bracket) @ state.beliefs
               + (k.belief_bar * bracket) @ state.beliefs_bar)
    drive_d = k.belief_bar_desire @ state.beliefs_bar
    if np.any(k.belief_desire):
        drive_d = drive_d + k.belief_desire @ state.beliefs
    if np.any(k.ground_cross):
        drive_i = drive_i + k.ground_cross @ state.ground
    if np.any(k.intention_desire):
        drive_d = drive_d + k.intention_desire @ state.intentions
    sigma_i = (k.sigma @ state.intentions).tolist()
    desire_drive = ((k.desire * k.trigger) @ state.desires).tolist()
    self_i = cognition.self_coefficients(k, mode).tolist()
    I, D, G = state.intentions.tolist(), state.desires.tolist(), state.ground.tolist()
    total = 0.0
    for x in I:
        total += abs(x)
    total += eps

    def bounded(x):
        return 10.0 if x > 10.0 else (-10.0 if x < -10.0 else x)
    new_i = [bounded(I[a] + dt * (self_i[a] * I[a]
                                  + ((1.0 - abs(I[a]) / total) if k.persistence else 1.0)
                                  * sigma_i[a] + desire_drive[a] + drive_i.tolist()[a]
                                  + k.ground[a] * G[a]))
             for a in range(len(I))]
    new_d = [bounded(D[d] + dt * (k.desire_self[d] * D[d] + drive_d.tolist()[d]))
             for d in range(len(D))]
    return new_i, new_d


def test_compiled_step_equals_the_plain_float_step(domain):
    """`CognitiveSystem.step` (NumPy's `.dot` products, `kernels.euler_step`) against the
    plain-float form as bit patterns: random magnitudes, states and modes, persistence on
    and off, with and without the links that are zero in the office (G_b on I_a, I on D)."""
    rng = np.random.default_rng(21)
    for case in range(400):
        k = random_coefficients(domain, rng)
        if case % 2:
            k.ground_cross[:] = rng.normal(0, 0.3, k.ground_cross.shape) * (1 - np.eye(
                len(k.ground_cross)))
            k.intention_desire[:] = rng.normal(0, 0.3, k.intention_desire.shape)
        k.persistence = np.array(1.0 if case % 3 else 0.0)
        state = random_state(domain, rng)
        mode = int(rng.integers(-1, len(domain.tasks)))
        want_i, want_d = _plain_step(state, k, 0.05, 1e-6, mode)
        CognitiveSystem(k, 0.05, 1e-6).step(state, mode)
        assert state.intentions.view(np.int64).tolist() == np.array(want_i).view(
            np.int64).tolist(), case
        assert state.desires.view(np.int64).tolist() == np.array(want_d).view(
            np.int64).tolist(), case


def test_cached_belief_terms_follow_a_reset(domain):
    """The cached system must notice beliefs changing (a completion reset)."""
    rng = np.random.default_rng(7)
    k = random_coefficients(domain, rng)
    state = random_state(domain, rng)
    system = CognitiveSystem(k, 0.05, 1e-6)
    for tick in range(30):
        if tick == 10:
            state.set_done(2)
        expected = cognition.reference_step(state, k, 0.05, 1e-6, 1)
        system.step(state, 1)
        np.testing.assert_allclose(state.intentions, expected.intentions, atol=1e-12)


def test_persistence_factor_eq3(domain):
    """Eq. 3 through the step: with sigma alone, dI_a/dt = PF(I_a) sum_b sigma_ab I_b."""
    k = domain.coefficients.copy()
    for name in ("intention_self", "commitment", "desire", "belief", "belief_bar", "ground"):
        getattr(k, name)[...] = 0.0
    n = len(domain.tasks)
    k.sigma = -(1.0 - np.eye(n))
    i = np.array([10.0, -5.0, 5.0, 0.0, 0.0])[:n]
    state = CognitiveState(i.copy(), np.zeros(len(domain.desires)), np.full(n, -10.0),
                           np.full(n, 10.0), np.zeros(n))
    CognitiveSystem(k, 0.01, 1e-9).step(state)
    pf = np.array([0.5, 0.75, 0.75, 1.0, 1.0])[:n]       # 1 - |I_a| / 20
    np.testing.assert_allclose(state.intentions, i + 0.01 * pf * (k.sigma @ i))


def test_belief_factor_eq5(domain):
    k = domain.coefficients
    sc, ao = domain.tasks.index("GetPensFromSC"), domain.tasks.index("GetPensFromAO")
    not_done = np.full(len(domain.tasks), 10.0)
    f = cognition.belief_factor(k, not_done)
    assert f[ao, sc] == 0.0 and f[sc, ao] == 0.0      # r = 1, C = 0 before the task is done
    assert f[0, 1] == 1.0                             # r = 0: the bracket is 1
    done_sc = not_done.copy()
    done_sc[sc] = -10.0
    assert cognition.belief_factor(k, done_sc)[ao, sc] == 1.0   # C = 1 once done


def test_ground_concepts_jump_and_fall_linearly():
    g = np.zeros(3)
    cognition.update_ground(g, np.array([1.0, 5.9, 7.0]), 0.1, 6.0, 5.0, 2.0)
    np.testing.assert_allclose(g, [5.0, 5.0, 0.0])
    for _ in range(10):  # one second outside r_p: 5 -> 2.5
        cognition.update_ground(g, np.array([9.0, 9.0, 9.0]), 0.1, 6.0, 5.0, 2.0)
    np.testing.assert_allclose(g, [2.5, 2.5, 0.0])
    for _ in range(20):
        cognition.update_ground(g, np.array([9.0, 9.0, 9.0]), 0.1, 6.0, 5.0, 2.0)
    np.testing.assert_allclose(g, 0.0)


def test_hebbian_eq4_only_coactive_pairs():
    sigma = np.full((3, 3), -0.01)
    np.fill_diagonal(sigma, 0.0)
    learning.hebbian_update(sigma, np.array([4.0, 2.0, 0.0]), 100.0)
    assert sigma[0, 1] == pytest.approx(-0.01 + 2.0 / 100)   # grows by beta_b / c1
    assert sigma[1, 0] == pytest.approx(-0.01 + 4.0 / 100)
    assert sigma[0, 2] == sigma[2, 0] == -0.01                # concept 2 not active
    assert np.all(np.diag(sigma) == 0)
    before = sigma.copy()
    learning.hebbian_update(sigma, np.array([4.0, 0.0, 0.0]), 100.0)  # one active: no pair
    np.testing.assert_array_equal(sigma, before)


def test_bi_eq6_scales_only_redundant_links_and_keeps_signs(domain):
    k = domain.coefficients.copy()
    before = k.copy()
    learning.bi_update(k, 2.0)
    r = k.redundancy > 0
    np.testing.assert_allclose(k.belief[r], 2.0 * before.belief[r])
    np.testing.assert_allclose(k.belief_bar[r], 2.0 * before.belief_bar[r])
    np.testing.assert_array_equal(k.belief[~r], before.belief[~r])
    np.testing.assert_array_equal(k.sigma, before.sigma)
    assert np.all(np.sign(k.belief) == np.sign(before.belief))


def test_bi_learned_inhibition_acts_only_after_the_partner_is_done(domain):
    """Eq. 5's purpose: before either pen task is done the learned links do nothing."""
    k = domain.coefficients.copy()
    for _ in range(10):
        learning.bi_update(k, 2.0)
    state = CognitiveState.initial(domain)
    plain = state.copy()
    learned = CognitiveSystem(k, 0.05, 1e-6)
    untrained = CognitiveSystem(domain.coefficients, 0.05, 1e-6)
    learned.step(state)
    untrained.step(plain)
    np.testing.assert_allclose(state.intentions, plain.intentions)
    sc, ao = domain.tasks.index("GetPensFromSC"), domain.tasks.index("GetPensFromAO")
    state.set_done(ao)
    plain.set_done(ao)
    learned.step(state)
    untrained.step(plain)
    assert state.intentions[sc] < plain.intentions[sc] - 0.1


def test_compiled_perception_equals_update_ground():
    """`kernels.perceive_targets` (the agent's per-tick perception) against the distances
    sqrt(x^2 + y^2) and `cognition.update_ground`, as bit patterns, inside and outside r_p
    and while a ground concept falls to 0."""
    from hdca_mj.agent import kernels
    rng = np.random.default_rng(2)
    ground_ref = np.zeros(5)
    ground_fast = np.zeros(5)
    falling = set()
    for i in range(500):
        offsets = rng.uniform(-9.0, 9.0, (5, 2)) * rng.choice([0.1, 1.0], (5, 1))
        if i >= 460:                                  # every target out of range: all fall
            offsets += 20.0
        distances = [float(np.sqrt(x * x + y * y)) for x, y in offsets.tolist()]
        cognition.update_ground(ground_ref, distances, 0.1, 6.0, 5.0, 2.0)
        got = np.full(5, np.nan)
        kernels.perceive_targets(offsets, ground_fast, 0.1, 6.0, 5.0, 2.0, got)
        assert got.view(np.int64).tolist() == np.array(distances).view(np.int64).tolist()
        assert ground_fast.view(np.int64).tolist() == ground_ref.view(np.int64).tolist()
        falling.update(g for g in ground_ref.tolist() if 0.0 < g < 5.0)
    assert falling and ground_ref.tolist() == [0.0] * 5


def test_perceive_serviced_is_perceive_targets_and_the_guards_count():
    """`kernels.perceive_serviced` against `perceive_targets` (bit patterns) and the count
    `automaton.completed_guard` makes (values at, below and above 0.5, and NaN)."""
    from hdca_mj.agent import kernels
    rng = np.random.default_rng(5)
    ground_ref, ground_fast = np.zeros(5), np.zeros(5)
    counts = set()
    for i in range(300):
        offsets = rng.uniform(-9.0, 9.0, (5, 2)) * rng.choice([0.1, 1.0], (5, 1))
        serviced = rng.choice([0.0, 0.5, 0.50000001, 1.0, np.nan], 5)
        want, got = np.full(5, np.nan), np.full(5, np.nan)
        kernels.perceive_targets(offsets, ground_ref, 0.1, 6.0, 5.0, 2.0, want)
        n = kernels.perceive_serviced(offsets, serviced, ground_fast, 0.1, 6.0, 5.0, 2.0, got)
        assert got.view(np.int64).tolist() == want.view(np.int64).tolist()
        assert ground_fast.view(np.int64).tolist() == ground_ref.view(np.int64).tolist()
        assert n == len([v for v in serviced.tolist() if v > 0.5])
        counts.add(n)
    assert len(counts) >= 4


def test_graded_ground_decreases_with_distance_and_is_the_boost_at_zero():
    d = np.array([0.0, 1.0, 6.0, 12.0, 30.0])
    g = cognition.graded_ground(d, 5.0, 6.0)
    assert g[0] == 5.0 and np.all(np.diff(g) < 0) and np.all(g > 0)
    np.testing.assert_allclose(g[2], 5.0 / np.e)


def test_graded_links_zero_or_no_graded_input_change_nothing(domain):
    """Links h = 0 (the switch off): the step with graded concepts equals the step without,
    bit for bit; links on, the input adds dt h Gt."""
    rng = np.random.default_rng(3)
    k = random_coefficients(domain, rng)
    state = random_state(domain, rng)
    state.intentions[:] = rng.uniform(-3, 3, len(state.intentions))
    graded = cognition.graded_ground(rng.uniform(0, 25, len(domain.tasks)), 5.0, 6.0)
    a, b = state.copy(), state.copy()
    CognitiveSystem(k, 0.1, 1e-6).step(a, 1)
    CognitiveSystem(k, 0.1, 1e-6).step(b, 1, graded)
    assert a.intentions.tobytes() == b.intentions.tobytes()
    k.graded = rng.normal(0, 0.1, k.graded.shape)
    c = state.copy()
    CognitiveSystem(k, 0.1, 1e-6).step(c, 1, graded)
    np.testing.assert_allclose(c.intentions - a.intentions, 0.1 * k.graded @ graded,
                               atol=1e-12)


def test_graded_rule_raises_the_demonstrated_first_task_where_it_was_chosen():
    """The Hebbian graded rule, covariance form: two places, a different first task from
    each; the learned input at each place favours the task chosen there."""
    n = 3
    near_a = cognition.graded_ground([1.0, 12.0, 12.0], 5.0, 6.0)
    near_b = cognition.graded_ground([12.0, 1.0, 12.0], 5.0, 6.0)
    products, post, pre = np.zeros((n, n)), np.zeros(n), np.zeros(n)
    for gt, first in ((near_a, 0), (near_b, 1)):
        levels = np.zeros(n)
        seq = [first, 1 - first, 2]
        levels[seq] = [9.0, 8.0, 7.0]
        learning.graded_update(products, gt, levels, seq, 200.0)
        post[seq] += levels[seq] - levels[seq].mean()
        pre += gt
    h = learning.graded_links(products, post, pre, 2, 200.0)
    assert (h @ near_a)[0] > (h @ near_a)[1]
    assert (h @ near_b)[1] > (h @ near_b)[0]
    # Task 2, last from both places: no place-independent push (the covariance form).
    np.testing.assert_allclose(h[2], 0.0, atol=1e-12)


def test_stability_check_bounds_the_graded_links(domain):
    from hdca_mj.agent import stability
    k = domain.coefficients.copy()
    assert stability.check(k, 0.1, domain.tasks, domain.desires, 5.0) is None
    k.graded[0, :] = 0.5              # 0.1 * 2.5 * 5 = 1.25 activation per step
    problem = stability.check(k, 0.1, domain.tasks, domain.desires, 5.0)
    assert problem and "coefficients.graded of MailLetter" in problem
    k.graded[0, :] = np.nan
    assert "finite" in stability.check(k, 0.1, domain.tasks, domain.desires, 5.0)


def _random_coefficients(rng, n_t, n_d, symmetric, coupled, scale):
    from types import SimpleNamespace
    sigma = rng.normal(0.0, scale, (n_t, n_t))
    if symmetric:
        sigma = (sigma + sigma.T) / 2
    if rng.random() < 0.5:                       # a single mutual inhibition, as in the files
        sigma = np.full((n_t, n_t), -abs(rng.normal(0.0, scale)))
        np.fill_diagonal(sigma, 0.0)
    return SimpleNamespace(
        intention_self=rng.normal(-0.5, 2.0 * scale + 0.5, n_t),
        commitment=rng.normal(0.0, scale + 0.5, n_t),
        desire_self=-np.abs(rng.normal(0.5, 2.0, n_d)),
        sigma=sigma,
        intention_desire=(rng.normal(0.0, scale, (n_d, n_t)) if coupled
                          else np.zeros((n_d, n_t))),
        desire=rng.normal(0.0, scale, (n_t, n_d)),
        trigger=(rng.random((n_t, n_d)) < 0.5).astype(float),
        graded=np.zeros((n_t, n_t)))


def test_stability_bound_never_accepts_what_the_eigenvalues_refuse():
    """Gershgorin's bound before the eigenvalues (stability._bounded): the same verdict and
    message as the eigenvalues alone, on random coefficients around the stability boundary
    (symmetric and not, with and without eq. 1's a3/a5 links); the bound decides many."""
    from hdca_mj.agent import stability
    rng = np.random.default_rng(0)
    decided = refused = 0
    for i in range(600):
        n_t, n_d = int(rng.integers(1, 9)), int(rng.integers(1, 4))
        k = _random_coefficients(rng, n_t, n_d, bool(rng.integers(2)), rng.random() < 0.4,
                                 float(rng.choice([0.01, 0.3, 1.0, 3.0, 8.0])))
        tasks = tuple(f"T{a}" for a in range(n_t))
        desires = tuple(f"D{d}" for d in range(n_d))
        for dt in (0.1, 0.5):
            exact = stability.check(k, dt, tasks, desires, bound=False)
            assert stability.check(k, dt, tasks, desires) == exact
            bounded = stability._bounded(k, dt)
            assert not (bounded and exact is not None and "intention_intention" in exact)
            decided += bounded
            refused += exact is not None
    assert decided > 200 and refused > 200, (decided, refused)


def test_stability_bound_decides_a_large_domain_of_the_files_kind(domain):
    """The office's coefficients repeated to 160 tasks (one mutual inhibition): the bound
    decides without an eigenvalue, and the eigenvalues agree."""
    from types import SimpleNamespace
    from hdca_mj.agent import stability
    k0, n = domain.coefficients, 160
    sigma = np.full((n, n), k0.sigma[0, 1])
    np.fill_diagonal(sigma, 0.0)
    k = SimpleNamespace(intention_self=np.full(n, k0.intention_self[0]),
                        commitment=np.full(n, k0.commitment[0]), desire_self=np.full(n, -0.5),
                        sigma=sigma, intention_desire=np.zeros((n, n)), desire=np.eye(n),
                        trigger=np.eye(n), graded=np.zeros((n, n)))
    assert stability._bounded(k, 0.1)
    tasks, desires = tuple(f"T{a}" for a in range(n)), tuple(f"D{a}" for a in range(n))
    assert stability.check(k, 0.1, tasks, desires) is None
    k.sigma = sigma * 70.0            # -0.7/s each: the coupled mode at about -111/s, unstable
    assert not stability._bounded(k, 0.1)
    problem = stability.check(k, 0.1, tasks, desires)
    assert problem and "the eigenvalue" in problem and "in mode T0 " in problem
