"""Stability of the cognitive step: forward Euler at the control step dt.

The agent integrates eqs. 1-3 and 5 with one forward-Euler step per control tick
(`hdca_mj.agent.cognition`). For a linear mode dx/dt = lambda x, one step multiplies x by
1 + dt lambda. Where the ODE decays (Re lambda <= 0), the step must decay too, and without
flipping sign from step to step:

    |1 + dt lambda| <= 1   and   Re(1 + dt lambda) >= 0

For a real lambda <= 0 both say lambda >= -1/dt (-10/s at dt = 0.1 s); between -1/dt and
-2/dt the activations would oscillate about their equilibrium, below -2/dt diverge (the
clip to [-10, 10] would hide it as a flip between the bounds). Growth (Re lambda > 0, such
as the commitment term of the current mode) is the ODE's own behaviour, bounded by the
clip, and is allowed.

Checked, for the coefficients an agent runs with:
  * every intention self term: intention_self, and intention_self + intention_commitment
    in the task's own mode;
  * every desire self term (desire_self);
  * the eigenvalues of the linear part of the intention equations in every mode m,
    A_m = diag(self_m) + diag(PF) sigma, at PF = 1 (the full coupling; PF lies in [0, 1],
    PF = 0 leaves the self terms). Belief and ground terms are inputs (constant between
    resets), not part of the linear part. With eq. 1's a3/a5 links (a desire fed by
    intentions) the linear part is that of intentions and desires together,
    [[A_m, k t], [u, diag(s_d)]].
    A bound goes first (`_bounded`, O(K^2) in the K tasks; the eigenvalues cost K
    eigen-decompositions of K x K, O(K^4): 3.8 s at 160 tasks on one core): Gershgorin's
    discs of the rows (and of the columns) of A_m, which hold every eigenvalue. Where
    sigma is symmetric (the domain files' single mutual inhibition) the eigenvalues are
    real, each within an interval [c_i - R_i, c_i + R_i], and the test is c_i - R_i >=
    -1/dt; otherwise every disc must lie in Re > 0 or in the stable half disc
    |1 + dt lambda| <= 1, Re(1 + dt lambda) >= 0. The mode changes one centre, so every
    mode's discs are the K rows with and without their commitment. Where the bound holds
    (with a margin of 1e-9/dt) the eigenvalues are not computed; where it fails they are,
    as before, and the verdict and message are theirs (tests/test_cognition.py: the bound
    never accepts what the eigenvalues refuse).
  * the graded ground links h of the graded_ground extension (`graded`), an input like the
    belief and ground terms (nothing feeds Gt, so h is not part of the linear part): finite,
    and with the largest graded ground concept (`graded_max`, the boost) one step moves an
    intention by at most 1 activation, dt sum_b |h_ab| Gt_max <= 1 (the deliberation's level
    step: one tick of it cannot reorder a deliberated sequence).

An eigenvalue the step does not hold is blamed on one link where one is the cause: the
largest link (I.b -> I.a, D.d -> I.a, I.a -> D.d) without which every mode would be stable,
named as the domain file's `[links]` writes it; otherwise the coefficient block.
"""
from __future__ import annotations

import numpy as np

# `Coefficients` (hdca_mj.agent.domain) in the annotations is not imported: the domain
# imports this module to check what it loads, and this module needs only the arrays.


def _shown(x: float, bound: float = 1.0) -> str:
    """`x` with as many digits as it takes not to read as `bound` (3 at least): a factor of
    1.0000004 is shown as such, never as a "1" that must be <= 1."""
    for digits in range(3, 18):
        text = f"{x:.{digits}g}"
        if float(text) != bound or x == bound:
            return text
    return repr(x)


def _bad(lam: complex, dt: float) -> bool:
    if lam.real > 0:
        return False
    m = 1 + dt * lam
    return abs(m) > 1 + 1e-12 or m.real < -1e-12


def _linear_base(k: Coefficients) -> tuple[np.ndarray, bool]:
    """The linear part without any mode's commitment (K x K, or (K + D) x (K + D) with
    eq. 1's a3/a5 links), and whether those links couple desires in."""
    linear = np.diag(np.asarray(k.intention_self, dtype=float)) + k.sigma
    coupled = bool(np.any(k.intention_desire))
    if coupled:
        linear = np.block([[linear, k.desire * k.trigger],
                           [k.intention_desire, np.diag(k.desire_self)]])
    return linear, coupled


def _bounded(k: Coefficients, dt: float) -> bool:
    """True if Gershgorin's discs put every eigenvalue of every mode's linear part where
    forward Euler at dt is stable (the module docstring); False: not decided by the bound."""
    base, _ = _linear_base(k)
    n_tasks = len(k.intention_self)
    if not np.all(np.isfinite(base)) or not np.all(np.isfinite(k.commitment)):
        return False
    centre = np.diag(base).copy()
    off = np.abs(base - np.diag(centre))
    committed = centre.copy()
    committed[:n_tasks] += k.commitment              # row m in mode m
    margin = 1e-9 / dt
    symmetric = np.array_equal(base, base.T)
    for radius in ((off.sum(axis=1),) if symmetric else (off.sum(axis=1), off.sum(axis=0))):
        discs = np.concatenate([centre - radius, committed - radius]), \
            np.concatenate([centre, committed]), np.concatenate([radius, radius])
        low, c, r = discs
        if symmetric:                                # real eigenvalues
            ok = low >= -1.0 / dt + margin
        else:
            ok = (low > margin) | ((np.abs(c + 1.0 / dt) + r <= 1.0 / dt - margin)
                                   & (low >= -1.0 / dt + margin))
        if np.all(ok):
            return True
    return False


def check(coefficients: Coefficients, dt: float, tasks: tuple[str, ...],
          desires: tuple[str, ...], graded_max: float | None = None,
          bound: bool = True) -> str | None:
    """None if the Euler step at `dt` is stable (see the module docstring), else a one-line
    message that names the coefficient, the element and the valid range. `graded_max`: the
    largest graded ground concept (None: the graded links are not checked). `bound`: try
    Gershgorin's bound before the eigenvalues (False: the eigenvalues always, the
    reference)."""
    problem = _check_graded(coefficients, dt, tasks, graded_max)
    if problem:
        return problem
    limit = f"valid range is >= {-1 / dt:g} /s (1 + dt*lambda >= 0 at cognition.dt = {dt:g} s)"
    k = coefficients
    for a, name in enumerate(tasks):
        for field, lam in (("intention_self", k.intention_self[a]),
                           ("intention_self + intention_commitment",
                            k.intention_self[a] + k.commitment[a])):
            if _bad(complex(lam), dt):
                return (f"coefficients.{field} of {name}: {lam:g} /s makes forward Euler "
                        f"multiply by {1 + dt * lam:g} per step (oscillates or diverges); "
                        f"{limit}")
    for d, name in enumerate(desires):
        lam = k.desire_self[d]
        if _bad(complex(lam), dt):
            return (f"coefficients.desire_self of {name}: {lam:g} /s makes forward Euler "
                    f"multiply by {1 + dt * lam:g} per step (oscillates or diverges); {limit}")
    if bound and _bounded(k, dt):
        return None
    found = _unstable_mode(_parts(k), dt)
    if found is None:
        return None
    m, lam = found
    factor = (f"forward Euler at cognition.dt = {dt:g} s multiplies by |1 + dt*lambda| = "
              f"{_shown(abs(1 + dt * lam))} (must be <= 1, real part >= 0)")
    link = _culprit(k, dt, tasks, desires) if len(tasks) <= CULPRIT_MAX_TASKS else None
    if link is not None:
        name, field, value = link
        return (f"the link {name} ({field} = {value:g} /s): in mode {tasks[m]} the linear part has the "
                f"eigenvalue {complex(lam):.3g} /s, for which {factor}; without this link "
                "the step is stable")
    return (f"coefficients.intention_intention (with intention_self, "
            f"intention_commitment): in mode {tasks[m]} the linear part has the "
            f"eigenvalue {complex(lam):.3g} /s, for which {factor}")


def _parts(k: Coefficients) -> dict:
    """The arrays of the linear part (copies, so that a link can be taken out)."""
    return {"self": np.asarray(k.intention_self, dtype=float).copy(),
            "commitment": np.asarray(k.commitment, dtype=float),
            "sigma": np.asarray(k.sigma, dtype=float).copy(),
            "desire": (np.asarray(k.desire, dtype=float) * k.trigger).copy(),
            "intention_desire": np.asarray(k.intention_desire, dtype=float).copy(),
            "desire_self": np.asarray(k.desire_self, dtype=float)}


def _unstable_mode(p: dict, dt: float) -> tuple[int, complex] | None:
    """The first mode whose linear part has an eigenvalue the Euler step at dt does not
    hold (its index and the eigenvalue), or None."""
    coupled = np.any(p["intention_desire"])
    for m in range(len(p["self"])):
        self_m = p["self"].copy()
        self_m[m] += p["commitment"][m]
        linear = np.diag(self_m) + p["sigma"]
        if coupled:   # eq. 1's a3/a5 links close a loop intention -> desire -> intention
            linear = np.block([[linear, p["desire"]],
                               [p["intention_desire"], np.diag(p["desire_self"])]])
        for lam in np.linalg.eigvals(linear):
            if _bad(complex(lam), dt):
                return m, complex(lam)
    return None


# The search for the one link that makes a step unstable takes out each link in turn and
# checks every mode again: links x tasks eigen-decompositions of a tasks x tasks matrix. Past
# this many tasks (160 tasks: minutes) it is skipped and the message names the coefficient
# block; CULPRIT_TRIES bounds it to the largest links otherwise.
CULPRIT_MAX_TASKS = 24
CULPRIT_TRIES = 12


def _culprit(k: Coefficients, dt: float, tasks: tuple[str, ...],
             desires: tuple[str, ...]) -> tuple[str, str, float] | None:
    """The one link without which the step would be stable (SOURCE -> ROW, the field of the
    domain file that writes it, its value), the largest such in magnitude if several are; None when no single link
    is the cause (the message then names the coefficient block)."""
    base = _parts(k)
    links = []
    for key, row_kind, col_kind in (("sigma", "I", "I"), ("desire", "I", "D"),
                                    ("intention_desire", "D", "I")):
        arr = base[key]
        rows = tasks if row_kind == "I" else desires
        cols = tasks if col_kind == "I" else desires
        for a, b in zip(*np.nonzero(arr)):
            if key == "sigma" and a == b:
                continue
            links.append((abs(arr[a, b]), key, a, b,
                          f"{col_kind}.{cols[b]} -> {row_kind}.{rows[a]}"))
    for _, key, a, b, name in sorted(links, key=lambda t: -t[0])[:CULPRIT_TRIES]:
        p = _parts(k)
        value = float(p[key][a, b])
        p[key][a, b] = 0.0
        if _unstable_mode(p, dt) is None:
            source, row = name.split(" -> ")
            return name, f'links."{row}"."{source}"', value
    return None


def _check_graded(k: Coefficients, dt: float, tasks: tuple[str, ...],
                  graded_max: float | None) -> str | None:
    h = np.asarray(k.graded, dtype=float)
    if not np.any(h):
        return None
    if not np.all(np.isfinite(h)):
        return "coefficients.graded: the graded ground links must be finite"
    if graded_max is None:
        return None
    rows = np.abs(h).sum(axis=1) * graded_max * dt
    a = int(np.argmax(rows))
    if rows[a] > 1.0 + 1e-12:
        return (f"coefficients.graded of {tasks[a]}: the graded ground input moves the "
                f"intention by up to {rows[a]:.3g} activation per step (dt sum_b |h_ab| "
                f"Gt_max); valid range is <= 1 (the deliberation's level step)")
    return None
