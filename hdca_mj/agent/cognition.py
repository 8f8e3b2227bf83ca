"""The cognitive system: activation ODEs of BDI elements and ground concepts.

Every equation of the paper's reactive cognition lives here:

  eq. 1   dX/dt = sum of coefficient * activation over connected elements
  eq. 2   the coefficient on I_b in dI_a/dt is sigma_ab * PF(I_a)          (b != a)
  eq. 3   PF(I_a) = 1 - |I_a| / (sum_i |I_i| + eps)
  eq. 5   IC(I_a, B_b) = k_ab [r_ab C_ab + (1 - r_ab)],  C_ab = (B_bbar - 10) / -20

In full, for tasks a, b (T of them), desires d (D) and ground concepts G (one per target),
in the mode of task m (the hybrid automaton's current mode; [a = m] is 1 in a's own mode):

  dI_a/dt = (s_a + c_a [a = m]) I_a + sum_{b != a} sigma_ab PF(I_a) I_b + sum_d k_ad t_ad D_d
            + sum_b IC(I_a, B_b) B_b + IC(I_a, B_bbar) B_bbar + g_a G_a + sum_{b != a} g_ab G_b
  dD_d/dt = s_d D_d + sum_b q_db B_bbar + sum_b p_db B_b + sum_b u_db I_b
            (u: eq. 1's a3 I_RC + a5 I_GC, a desire fed by intentions; g_ab, p, u are the
            domain's `[links]`, zero unless written)
  dB/dt   = 0   (beliefs are -10 or +10 and change only by mode-transition resets)
  G_a     = boost while the target is within r_p; outside it G_a falls linearly to its
            baseline 0 (dG_a/dt = -boost / tau until G_a = 0), so targets are co-active
            (both > 0, eq. 4) only for a bounded time after leaving r_p

With the graded_ground extension (a mechanism switch, off by default; not the paper's), each
target also has a graded ground concept Gt_a = boost exp(-d_a / L) (`graded_ground`: d_a the
straight-line distance to the target, L the domain's `graded_ground.length_scale`), which
adds sum_b h_ab Gt_b to dI_a/dt (h: the `graded` links, learned by `learning.graded_update`).
It is an input like G (set by perception, nothing feeds it), kept beside the state vector.

Integration is one forward-Euler step per control tick, then a clip to [-10, 10] (with the
leak terms s_a, s_d this keeps the linear system bounded).

The equations are written twice, and only twice: `CognitiveSystem.step` is the vectorised
form the agents run (belief terms cached between resets), and `reference_step` follows the
equations term by term in plain Python, the slow path the tests check the fast one against.
Whether forward Euler at the control step is stable for given coefficients is checked on
load (`hdca_mj.agent.stability`).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from hdca_mj.agent import kernels
from hdca_mj.agent.domain import ACTIVATION_BOUND, Coefficients, Domain

BELIEF_TRUE = 10.0
BELIEF_FALSE = -10.0


@dataclasses.dataclass
class CognitiveState:
    """Activations of every cognitive element (all arrays are float64).

    intentions (T,), desires (D,), beliefs (T,) "task done", beliefs_bar (T,) "task not
    done" (always -beliefs), ground (T,) ground concepts of the tasks' targets.
    """

    intentions: np.ndarray
    desires: np.ndarray
    beliefs: np.ndarray
    beliefs_bar: np.ndarray
    ground: np.ndarray

    @classmethod
    def initial(cls, domain: Domain) -> "CognitiveState":
        """The domain's initial activations, every array a view of one buffer in the order
        of `values` (which then reads them in one call)."""
        n, n_d = len(domain.tasks), len(domain.desires)
        packed = np.concatenate([domain.initial_intentions, domain.initial_desires,
                                 np.full(n, BELIEF_FALSE), np.full(n, BELIEF_TRUE),
                                 np.zeros(n)]).astype(float)
        state = cls(*np.split(packed, np.cumsum([n, n_d, n, n])))
        state._packed = packed
        return state

    def copy(self) -> "CognitiveState":
        return CognitiveState(*(getattr(self, f.name).copy() for f in dataclasses.fields(self)))

    def set_done(self, task: int) -> None:
        self.beliefs[task] = BELIEF_TRUE
        self.beliefs_bar[task] = BELIEF_FALSE

    _packed = None      # `initial`'s buffer, of which the five arrays are views in order

    def values(self) -> list[float]:
        """Every activation as a list: intentions, desires, beliefs, belief complements,
        ground concepts (the order of `element_names`)."""
        p = self._packed
        if (p is not None and self.intentions.base is p and self.desires.base is p
                and self.beliefs.base is p and self.beliefs_bar.base is p
                and self.ground.base is p):      # (no array was replaced)
            return p.tolist()
        return (self.intentions.tolist() + self.desires.tolist() + self.beliefs.tolist()
                + self.beliefs_bar.tolist() + self.ground.tolist())

    def vector(self) -> np.ndarray:
        """`values` as an array."""
        return np.array(self.values())


def element_names(domain: Domain) -> list[str]:
    """Names of the entries of `CognitiveState.vector()`, in order."""
    return ([f"I.{t}" for t in domain.tasks] + [f"D.{d}" for d in domain.desires]
            + [f"B.{t}" for t in domain.tasks] + [f"Bbar.{t}" for t in domain.tasks]
            + [f"G.{g}" for g in domain.targets])


def belief_factor(coefficients: Coefficients, beliefs_bar: np.ndarray) -> np.ndarray:
    """Eq. 5's bracket r_ab C_ab + (1 - r_ab), with C_ab = (B_bbar - 10) / -20. Shape (T, T)."""
    c = (beliefs_bar - 10.0) / -20.0
    r = coefficients.redundancy
    return r * c[None, :] + (1.0 - r)


def self_coefficients(coefficients: Coefficients, mode: int | None) -> np.ndarray:
    """The self term of each dI_a/dt in `mode` (a task index; None or -1: no task mode)."""
    out = coefficients.intention_self.copy()
    if mode is not None and mode >= 0:
        out[mode] += coefficients.commitment[mode]
    return out


def update_ground(ground: np.ndarray, target_distances: np.ndarray, dt: float,
                  radius_of_perception: float, boost: float, decay_time: float) -> None:
    """Ground concepts, in place: the boost inside r_p, a linear fall to 0 outside it.

    Args:
      ground: (T,) ground-concept activations.
      target_distances: (T,) distance (m) from the agent to each target (array or list).
      dt: time step (s); radius_of_perception r_p (m); boost (activation);
      decay_time: seconds to fall from the boost to 0.
    """
    fall = dt * boost / decay_time
    ground[:] = [boost if r <= radius_of_perception else max(g - fall, 0.0)
                 for g, r in zip(ground.tolist(), list(target_distances))]


def graded_ground(target_distances, boost: float, length_scale: float) -> np.ndarray:
    """The graded ground concepts Gt_a = boost exp(-d_a / length_scale), (T,): how near each
    target is at every range, decreasing in the straight-line distance d_a (m)."""
    return boost * np.exp(-np.asarray(target_distances, dtype=float) / length_scale)


class CognitiveSystem:
    """The agents' cognitive step (eqs. 1-3, 5): one forward-Euler step in the current mode,
    then the clip to [-10, 10]. The belief terms are cached: beliefs change only at
    mode-transition resets, so
    their contributions (eq. 5) are constant between transitions and are recomputed only
    when the beliefs change. sigma is read at every step (Hebbian learning changes it during
    a run); the other coefficients are read once, at construction.

    The two sums over other elements (sigma I and k t D) are NumPy matrix products (NumPy's
    BLAS sums differ from a plain sum in the last bit, so they stay NumPy's); the rest of
    each element's rate, the Euler step and the clip are one compiled call
    (`kernels.euler_step`), the equation as written per element.
    """

    def __init__(self, coefficients: Coefficients, dt: float, eps: float):
        self.coefficients = coefficients
        self.dt, self.eps = dt, eps
        self._desire_k = coefficients.desire * coefficients.trigger
        self._self_by_mode = {m: self_coefficients(coefficients, m)
                              for m in [None, *range(len(coefficients.intention_self))]}
        self._self_d = np.array(coefficients.desire_self, dtype=float)
        self._ground_k = np.array(coefficients.ground, dtype=float)
        # The links that are zero in most domains (the paper's office): their matrix
        # products run only where some entry is not 0, so the others' arithmetic is unchanged.
        self._ground_cross = (coefficients.ground_cross
                              if np.any(coefficients.ground_cross) else None)
        self._intention_desire = (coefficients.intention_desire
                                  if np.any(coefficients.intention_desire) else None)
        self._graded = coefficients.graded if np.any(coefficients.graded) else None
        self._pf = bool(coefficients.persistence)   # eq. 3 on; off: PF = 1
        self._key = b""
        self._drive_i = self._drive_d = None

    def _belief_drives(self, state: CognitiveState) -> tuple[np.ndarray, np.ndarray]:
        key = state.beliefs.tobytes()
        if key != self._key:
            k = self.coefficients
            bracket = belief_factor(k, state.beliefs_bar)
            self._drive_i = ((k.belief * bracket) @ state.beliefs
                             + (k.belief_bar * bracket) @ state.beliefs_bar)
            drive_d = k.belief_bar_desire @ state.beliefs_bar
            if np.any(k.belief_desire):
                drive_d = drive_d + k.belief_desire @ state.beliefs
            self._drive_d = drive_d
            self._key = key
        return self._drive_i, self._drive_d

    def step(self, state: CognitiveState, mode: int | None = None,
             graded: np.ndarray | None = None) -> None:
        """One forward-Euler step in `mode`, in place, then the clip; equals `reference_step`.
        `graded`: the graded ground concepts (T,) (`graded_ground`; None: none).

        The sums over other elements are NumPy matrix products here; the rest of each
        element's rate, the Euler step and the clip are `kernels.euler_step`."""
        drive_i, drive_d = self._belief_drives(state)
        i, d = state.intentions, state.desires
        if self._ground_cross is not None:          # G_b of other tasks' targets on I_a
            drive_i = drive_i + self._ground_cross.dot(state.ground)
        if self._graded is not None and graded is not None:   # the graded_ground extension
            drive_i = drive_i + self._graded.dot(graded)
        if self._intention_desire is not None:      # eq. 1's a3/a5: intentions on desires
            drive_d = drive_d + self._intention_desire.dot(i)
        # (`a.dot(x)` is `a @ x`, the same BLAS matrix-vector product, with less dispatch.)
        kernels.euler_step(
            i, d, state.ground, self.coefficients.sigma.dot(i), self._desire_k.dot(d),
            drive_i, drive_d, self._self_by_mode[mode if mode is not None and mode >= 0 else None],
            self._self_d, self._ground_k, self.dt, ACTIVATION_BOUND, self._pf, self.eps)


def reference_step(state: CognitiveState, coefficients: Coefficients, dt: float,
                   eps: float, mode: int | None = None,
                   graded: np.ndarray | None = None) -> CognitiveState:
    """`CognitiveSystem.step`, written term by term from the paper's equations (slow; the
    tests check the fast path against it). `graded`: the graded ground concepts (T,) of the
    graded_ground extension, or None. Returns the new state."""
    k = coefficients
    n_t, n_d = len(state.intentions), len(state.desires)
    I, D = list(state.intentions), list(state.desires)
    B, Bbar, G = list(state.beliefs), list(state.beliefs_bar), list(state.ground)
    total = sum(abs(x) for x in I) + eps
    new_i, new_d = [], []
    for a in range(n_t):
        rate = k.intention_self[a] * I[a]
        if a == mode:
            rate += k.commitment[a] * I[a]                               # the mode's own term
        pf = 1.0 - abs(I[a]) / total if k.persistence else 1.0           # eq. 3
        for b in range(n_t):
            if b != a:
                rate += k.sigma[a, b] * pf * I[b]                        # eq. 2
        for dd in range(n_d):
            rate += k.desire[a, dd] * k.trigger[a, dd] * D[dd]           # triggers
        for b in range(n_t):
            c = (Bbar[b] - 10.0) / -20.0                                 # C_ab
            r = k.redundancy[a, b]
            rate += k.belief[a, b] * (r * c + (1 - r)) * B[b]            # eq. 5
            rate += k.belief_bar[a, b] * (r * c + (1 - r)) * Bbar[b]     # eq. 5, b bar
        rate += k.ground[a] * G[a]
        for b in range(n_t):
            if b != a:
                rate += k.ground_cross[a, b] * G[b]                      # [links] G_b
        if graded is not None:
            for b in range(n_t):
                rate += k.graded[a, b] * graded[b]                       # extension: h Gt
        new_i.append(min(10.0, max(-10.0, I[a] + dt * rate)))
    for dd in range(n_d):
        rate = k.desire_self[dd] * D[dd]
        for b in range(n_t):
            rate += k.belief_bar_desire[dd, b] * Bbar[b]
            rate += k.belief_desire[dd, b] * B[b]                        # eq. 1's a1
            rate += k.intention_desire[dd, b] * I[b]                     # eq. 1's a3, a5
        new_d.append(min(10.0, max(-10.0, D[dd] + dt * rate)))
    return CognitiveState(np.array(new_i), np.array(new_d), np.array(B), np.array(Bbar),
                          np.array(G))
