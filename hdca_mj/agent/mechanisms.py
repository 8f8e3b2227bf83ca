"""Mechanism switches: every mechanism that shapes an agent's behaviour, on or off in data.

The paper's mechanisms are switched by an agent kind's own fields (`distance_bias`,
`minimal_effort`: AR's deliberative rules; `learning`: which of Hebbian (eq. 4) and BI
(eq. 6) learning the kind trains and uses) and by `persistence_factor` below (eq. 3). The
others are ours, not the paper's, and are switched here too, so that an ablation is a file:

  persistence_factor  eq. 3: the coefficient on I_b in dI_a/dt is sigma_ab PF(I_a); off:
                      PF = 1, the coefficient is sigma_ab.
  commitment          the extra self term c_a I_a of dI_a/dt in task a's own mode; off: none.
  ground_intention    the ground concept -> intention link g_a G_a (a proximity bias in
                      every agent); off: g = 0.
  desire_drive        dD_d/dt = s_d D_d + sum_b q_db Bbar_b, the desire dynamics that make a
                      desire fall once a task serving it is done (the getPens desire halves
                      once either pen task is done); off: dD_d/dt = 0, every desire stays at
                      its initial activation.
  intention_desire    eq. 1's a3/a5 links (a desire fed by intentions, `[links."D.d"]
                      "I.task"` in the domain file); off: those links are 0.
  graded_ground       (an extension, off by default) every target's graded ground concept
                      Gt_a = boost exp(-d_a / length_scale), d_a the straight-line distance
                      (m) to the target: how near it is at every range, not only inside
                      r_p. The agent's first selection waits `graded_ground.settle_time`
                      of cognition at its start, during which Gt feeds intentions through
                      the links h_ab (`graded`: Gt_b on dI_a/dt; zero unless learned,
                      `learning.graded_update`): a start-dependent input for every task
                      at the first choice. After it the input is off (on throughout a run,
                      the learned drive of a task the demonstrator puts late from
                      everywhere pulls its intention below 0 and the agent finishes with
                      it undone: measured, geography_graded). Off: h = 0, no settling,
                      the agent as without the extension.
  minimal_effort_always  (ours, off by default) the minimal-effort rule at every task
                      selection of a kind that has it (`minimal_effort`: AR), not only when
                      deliberation runs: a selection without deliberation (one candidate
                      left, or one clearly ahead) first precludes every remaining task
                      redundant with a done one, as deliberation would (its intention to
                      `deliberation.precluded_level`), so such a task is dropped when it
                      would be chosen, for example the second pen task when it is the only
                      candidate left. The transition lists what it precluded. Off: the rule
                      acts only in deliberation (the paper's, and the records'); kinds
                      without the rule are unaffected either way.
  tie_break           how deliberation orders candidates of exactly equal utility:
                      "initial_priorities" (the agent's initial intentions, then task order)
                      or "task_order" (the domain file's task order alone: a neutral rule).
  tie_margin          the margin (activation) within which candidates are essentially equal
                      and deliberation runs at a transition; absent: the domain's
                      `deliberation.tie_margin`. 0: deliberation only on exact ties and
                      interruptions.

A domain file's `[mechanisms]` table sets the defaults of every agent kind (all on but the
graded_ground extension and minimal_effort_always, ties by initial priorities); an agent kind's `mechanisms = {...}`
overrides some of them. Unknown keys are errors. `apply` turns the coefficient switches into the coefficients an agent runs
with; the others are read by the agent (`HDCAAgent`) and deliberation.
"""
from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import ValidationError

from hdca_mj.util.schema import FiniteFloat, Strict, describe, field_path, rule

TIE_BREAKS = ("initial_priorities", "task_order")
SWITCHES = ("persistence_factor", "commitment", "ground_intention", "desire_drive",
            "intention_desire", "graded_ground", "minimal_effort_always")
KEYS = (*SWITCHES, "tie_break", "tie_margin")


@dataclasses.dataclass(frozen=True)
class Mechanisms:
    """The switches of one agent kind (see the module docstring)."""

    persistence_factor: bool = True
    commitment: bool = True
    ground_intention: bool = True
    desire_drive: bool = True
    intention_desire: bool = True
    graded_ground: bool = False
    minimal_effort_always: bool = False
    tie_break: str = "initial_priorities"
    tie_margin: float | None = None

    def off(self) -> list[str]:
        """The names of the switches that differ from the defaults (for reports)."""
        default = Mechanisms()
        return [f.name for f in dataclasses.fields(self)
                if getattr(self, f.name) != getattr(default, f.name)]


class Switches(Strict):
    """The schema of a `[mechanisms]` table: the switches it sets (the others are left to
    the table below it: the domain's defaults, then `Mechanisms()`)."""

    persistence_factor: bool | None = None
    commitment: bool | None = None
    ground_intention: bool | None = None
    desire_drive: bool | None = None
    intention_desire: bool | None = None
    graded_ground: bool | None = None
    minimal_effort_always: bool | None = None
    tie_break: Literal["initial_priorities", "task_order"] | None = None
    tie_margin: Annotated[FiniteFloat, rule(lambda v: v >= 0, lambda v: f"{v!r}: a number "
                                            ">= 0 (activation)")] | None = None

    def over(self, base: Mechanisms = Mechanisms()) -> Mechanisms:
        """`base` with the switches this table sets."""
        return dataclasses.replace(base, **{k: getattr(self, k) for k in self.model_fields_set})


def parse(raw: Any, field: str, base: Mechanisms = Mechanisms()) -> Mechanisms:
    """A `[mechanisms]` table (or an agent kind's `mechanisms`) over `base`. Raises
    ValueError('FIELD.KEY: problem') naming the field and the valid choices."""
    try:
        switches = Switches.model_validate(raw)
    except ValidationError as e:
        parts, text = describe(e, Switches)
        raise ValueError(f"{'.'.join([field, field_path(parts)]).rstrip('.')}: {text}") from None
    return switches.over(base)


def apply(coefficients, mechanisms: Mechanisms):
    """The coefficients with the coefficient switches applied, in place (and returned)."""
    if not mechanisms.persistence_factor:
        coefficients.persistence = np.zeros(())
    if not mechanisms.commitment:
        coefficients.commitment = np.zeros_like(coefficients.commitment)
    if not mechanisms.ground_intention:
        coefficients.ground = np.zeros_like(coefficients.ground)
        coefficients.ground_cross = np.zeros_like(coefficients.ground_cross)
    if not mechanisms.desire_drive:
        coefficients.desire_self = np.zeros_like(coefficients.desire_self)
        coefficients.belief_bar_desire = np.zeros_like(coefficients.belief_bar_desire)
        coefficients.belief_desire = np.zeros_like(coefficients.belief_desire)
        coefficients.intention_desire = np.zeros_like(coefficients.intention_desire)
    if not mechanisms.intention_desire:
        coefficients.intention_desire = np.zeros_like(coefficients.intention_desire)
    if not mechanisms.graded_ground:
        coefficients.graded = np.zeros_like(coefficients.graded)
    return coefficients
