"""Domain files: tasks, targets, BDI elements, coefficients, initial activations, agent kinds.

A domain file (TOML, see `tasks/office_errands.toml` for the documented format) is loaded
into a `Domain`: names, and NumPy arrays laid out for the vectorised cognitive step. Loading
validates everything and fails with a `DomainError` whose one-line message names the field.

Size: over 500 lines because the domain file's meaning checks (signs the paper fixes,
links against tasks and desires, redundancy sets, agent kinds, mechanisms) are validated by
hand here, each with its one-line message; moving them to pydantic models with a
meaning-check pass (as the world, experiment and sweep files are) is the open part of
issue 21's one way to validate.
"""
from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from hdca_mj.agent.mechanisms import Mechanisms
from hdca_mj.agent import mechanisms as _mechanisms
from hdca_mj.util.resources import data_dir

ACTIVATION_BOUND = 10.0
LEARNING_KINDS = ("hebbian", "bi")

# Coefficient classes: name -> (row kind, column kind, sign rule). The sign rules are the
# paper's (section 2.2); "neg" is strictly negative, "nonneg" >= 0, "nonpos" <= 0.
_COEFFICIENTS = {
    "intention_self": ("task", None, "nonpos"),
    "intention_commitment": ("task", None, "nonneg"),
    "intention_intention": ("task", "task", "neg"),
    "desire_intention": ("task", "desire", "nonneg"),
    "desire_trigger": ("task", "desire", "trigger"),
    "belief_intention_own": ("task", None, "neg"),
    "belief_bar_intention_own": ("task", None, "nonneg"),
    "belief_intention_redundant": ("task", "task", "neg"),
    "belief_bar_intention_redundant": ("task", "task", "nonneg"),
    "ground_intention": ("task", None, "nonneg"),
    "desire_self": ("desire", None, "nonpos"),
    "belief_bar_desire": ("desire", "task", "nonneg"),
}
_SIGN_TEXT = {
    "neg": "must be < 0 (paper, 2.2: inhibitory)",
    "nonneg": "must be >= 0 (paper, 2.2: excitatory or absent)",
    "nonpos": "must be <= 0 (a leak keeps the linear system bounded)",
    "trigger": "must be 0 or 1 (a perceptual trigger)",
}
_SECTIONS = {
    "cognition": ("dt", "epsilon", "activation_bound", "radius_of_perception", "ground_boost",
                  "ground_decay_time"),
    "deliberation": ("tie_margin", "top_level", "level_step", "precluded_level",
                     "distance_weight"),
    "navigation": ("speed", "heading_gain", "attractor_strength", "repeller_range",
                   "repeller_window", "repeller_window_margin", "repeller_weight",
                   "max_turn_rate", "heading_substeps", "waypoint_radius", "replan_period",
                   "replan_hysteresis", "service_request_radius", "stop_distance",
                   "braking_time", "reverse_speed"),
    "learning": ("c1", "gamma"),
    "perception": ("recheck_range",),
}
# Optional sections: absent, the mechanisms that need them cannot be switched on.
_OPTIONAL_SECTIONS = {
    "graded_ground": ("length_scale", "settle_time", "learning_scale"),
}
_TOP_LEVEL = ("domain", "tasks", "desires", "redundancy", "initial", "coefficients", "links",
              "agents", "mechanisms", "world_beliefs", *_SECTIONS, *_OPTIONAL_SECTIONS)
# Eq. 1's links, `[links."ROW"] SOURCE = {value, unit, why}`: which element kinds may feed
# which derivative (intention <- desire, belief, intention, ground concept; desire <- belief,
# intention; the paper's section 2.2). Beliefs change only by mode-transition resets and
# ground concepts by perception, so nothing feeds their derivatives.
_LINK_SOURCES = {"I": ("I", "D", "B", "Bbar", "G"), "D": ("B", "Bbar", "I")}
# World beliefs (ours): what a refusal of service tells the agent, and how deliberation
# treats a task whose target it believes so (`WorldBelief`).
REFUSAL_REASONS = ("closed", "empty")          # hdca_mj.suite.events.REFUSAL_REASONS
WORLD_BELIEF_DELIBERATION = ("defer", "preclude")


class DomainError(ValueError):
    """A domain or coefficients file that cannot be used; the message names the field."""


@dataclasses.dataclass(frozen=True)
class AgentKind:
    """An agent of the paper: which deliberation and which learned coefficients it has."""

    name: str
    deliberation: bool
    distance_bias: bool
    minimal_effort: bool
    learning: tuple[str, ...]
    mechanisms: Mechanisms = Mechanisms()   # hdca_mj.agent.mechanisms


@dataclasses.dataclass(frozen=True)
class Parameter:
    """A reconstructed parameter: its value, unit and the reason for the choice."""

    name: str
    value: Any
    unit: str
    why: str


@dataclasses.dataclass(frozen=True)
class WorldBelief:
    """A belief about the world, one element per task ("the task's target is closed"):
    activation -10 (not believed) or +10, set to +10 when the world refuses the task's
    service for `refusal`, back to -10 `hold` seconds later (None: never). While believed it
    adds `intention` * (W + 10) / 20 to dI/dt of its task (a belief's term in eq. 1, gated as
    eq. 5's C_ab), and deliberation treats the task by `deliberation`: "defer" (ordered
    after every other candidate: done later) or "preclude" (precluded, as the
    minimal-effort rule does)."""

    name: str
    refusal: str
    deliberation: str
    intention: float          # 1/s
    hold: float | None        # s


@dataclasses.dataclass
class Coefficients:
    """Every scalar coefficient of the cognitive system, as arrays (T tasks, D desires).

    Attributes (unit 1/s unless said otherwise):
      intention_self:   (T,)   self term of dI_a/dt (no persistence factor).
      commitment:       (T,)   extra self term of dI_a/dt in task a's own mode (the mode's
                        own differential equations, section 2.3.1).
      sigma:            (T, T) scalar part sigma_ab of the coefficient on I_b in dI_a/dt;
                        the diagonal is 0. Multiplied by PF(I_a) (eq. 2). Hebbian learning
                        (eq. 4) adds to it.
      desire:           (T, D) k_ad on D_d in dI_a/dt.
      trigger:          (T, D) perceptual triggers t_ad in {0, 1}.
      belief:           (T, T) k_ab on B_b ("b done") in dI_a/dt (eq. 5); the diagonal is
                        the own-task term.
      belief_bar:       (T, T) k_abbar on B_bbar ("b not done") in dI_a/dt (eq. 5).
      redundancy:       (T, T) r_ab in {0, 1} (eq. 5); BI learning (eq. 6) scales k where 1.
      ground:           (T,)   coefficient of the task's target ground concept on I_a.
      desire_self:      (D,)   self term of dD_d/dt.
      belief_bar_desire:(D, T) coefficient of B_bbar on dD_d/dt.
      persistence:      ()     1: eq. 3's persistence factor multiplies sigma; 0: PF = 1
                        (the `persistence_factor` mechanism switch off).
      ground_cross:     (T, T) coefficient of the ground concept of task b's target on
                        dI_a/dt, b != a (a `[links]` entry; the diagonal is 0: `ground`).
      belief_desire:    (D, T) coefficient of B_b ("b done") on dD_d/dt (eq. 1's a1 B_HC).
      intention_desire: (D, T) coefficient of I_b on dD_d/dt (eq. 1's a3 I_RC + a5 I_GC).
    """

    intention_self: np.ndarray
    commitment: np.ndarray
    sigma: np.ndarray
    desire: np.ndarray
    trigger: np.ndarray
    belief: np.ndarray
    belief_bar: np.ndarray
    redundancy: np.ndarray
    ground: np.ndarray
    desire_self: np.ndarray
    belief_bar_desire: np.ndarray
    persistence: np.ndarray = dataclasses.field(default_factory=lambda: np.ones(()))
    ground_cross: np.ndarray | None = None
    belief_desire: np.ndarray | None = None
    intention_desire: np.ndarray | None = None
    graded: np.ndarray | None = None

    def __post_init__(self):
        n_t, n_d = len(self.intention_self), len(self.desire_self)
        for name, shape in (("ground_cross", (n_t, n_t)), ("belief_desire", (n_d, n_t)),
                            ("intention_desire", (n_d, n_t)), ("graded", (n_t, n_t))):
            if getattr(self, name) is None:
                setattr(self, name, np.zeros(shape))

    def copy(self) -> "Coefficients":
        return Coefficients(**{f.name: getattr(self, f.name).copy()
                               for f in dataclasses.fields(self)})


@dataclasses.dataclass
class Domain:
    """A loaded, validated domain file."""

    name: str
    path: Path
    tasks: tuple[str, ...]            # intention / belief / mode names, in file order
    targets: tuple[str, ...]          # the target of each task (ground concept names)
    desires: tuple[str, ...]
    task_desire: tuple[int, ...]      # index of each task's desire
    initial_intentions: np.ndarray    # (T,)
    initial_desires: np.ndarray       # (D,)
    coefficients: Coefficients
    parameters: dict[str, dict[str, Parameter]]
    agents: dict[str, AgentKind]
    fingerprint: str = ""             # hash of the resolved file (hdca_mj.harness.fingerprint)
    redundancy_sets: tuple = ()       # tuples of task indices, one per redundancy set
    redundancy_set_names: tuple = ()  # one name per redundancy set (records, summaries)
    abbreviations: dict[str, str] = dataclasses.field(default_factory=dict)  # task: short
    world_beliefs: dict[str, WorldBelief] = dataclasses.field(default_factory=dict)

    def param(self, section: str, name: str) -> float:
        return self.parameters[section][name].value

    def abbreviation(self, task: str) -> str:
        """A task's short name for tables and plots (`tasks.NAME.abbreviation`; default:
        the task's name)."""
        return self.abbreviations.get(task, task)

    def agent(self, name: str) -> AgentKind:
        if name not in self.agents:
            raise DomainError(f"agent {name!r}: valid choices are {', '.join(self.agents)}")
        return self.agents[name]

    def all_parameters(self) -> list[Parameter]:
        """Every reconstructed parameter of the file (for the README's assumptions)."""
        return [p for section in self.parameters.values() for p in section.values()]


def default_domain_path() -> Path:
    return data_dir("tasks") / "office_errands.toml"


def read_toml(path: str | Path, what: str = "file") -> dict:
    """A TOML file as a dict; a missing or malformed file is a one-line DomainError."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise DomainError(f"{path}: no such {what}") from None
    except tomllib.TOMLDecodeError as e:
        raise DomainError(f"{path}: not valid TOML ({e})") from None


def load_domain(path: str | Path | None = None, overrides: Mapping | None = None,
                overrides_source: str = "overrides") -> Domain:
    """Loads and validates a domain file (default: tasks/office_errands.toml).

    Args:
      overrides: tables in the domain file's own layout (for example an experiment's
        `[domain.initial.intentions]`), merged over the file before validation. A bare
        number replaces only the `value` of a {value, unit, why} parameter.
      overrides_source: named in error messages about the overrides.
    """
    path = Path(path) if path is not None else default_domain_path()
    raw = read_toml(path, "domain file")
    if overrides:
        try:
            raw = _merge(raw, overrides, "")
        except DomainError as e:
            raise DomainError(f"{overrides_source}: {e}") from None
    try:
        domain = _build(raw, path)
    except DomainError as e:
        raise DomainError(f"{path}{' + ' + overrides_source if overrides else ''}: {e}") from None
    from hdca_mj.harness.fingerprint import digest
    domain.fingerprint = digest(raw)
    return domain


def _merge(base: Mapping, over: Mapping, field: str) -> dict:
    out = dict(base)
    for key, value in over.items():
        sub = f"{field}.{key}" if field else key
        if key not in base:
            if _optional(field, key):     # a table a file may leave out: taken whole
                out[key] = value
                continue
            raise _fail(sub, f"unknown field; valid choices are {', '.join(base)}")
        old = base[key]
        if isinstance(old, Mapping) and isinstance(value, Mapping):
            out[key] = _merge(old, value, sub)
        elif isinstance(old, Mapping) and set(old) == {"value", "unit", "why"}:
            out[key] = {**old, "value": value}
        else:
            out[key] = value
    return out


def _optional(field: str, key: str) -> bool:
    """Keys an override may add: the `[mechanisms]` table or keys of it, an agent kind's
    `mechanisms`, and a new agent kind under `agents` (all validated in full like the
    file's own)."""
    agent_kind = field.startswith("agents.") and field.count(".") == 1
    return ((field == "" and key in ("mechanisms", "links")) or field.startswith("links")
            or field == "agents"
            or (agent_kind and key == "mechanisms")
            or field == "mechanisms" or (field.endswith(".mechanisms") and field.count(".") == 2))


def _fail(field: str, problem: str) -> DomainError:
    return DomainError(f"{field}: {problem}")


def _table(raw: Mapping, key: str, field: str) -> Mapping:
    value = raw.get(key)
    if not isinstance(value, Mapping):
        raise _fail(field, "missing table")
    return value


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(field, f"must be a number, got {value!r}")
    if not np.isfinite(value):
        raise _fail(field, "must be finite")
    return float(value)


def _parameter(raw: Any, field: str, name: str) -> Parameter:
    if not isinstance(raw, Mapping) or set(raw) != {"value", "unit", "why"}:
        raise _fail(field, "must be a table {value, unit, why}")
    return Parameter(name, _number(raw["value"], field + ".value"), str(raw["unit"]),
                     str(raw["why"]))


def _check_keys(table: Mapping, valid: tuple[str, ...] | list[str], field: str) -> None:
    for key in table:
        if key not in valid:
            raise _fail(f"{field}.{key}" if field else key,
                        f"unknown field; valid choices are {', '.join(valid)}")


def _activation(value: Any, field: str) -> float:
    x = _number(value, field)
    if not -ACTIVATION_BOUND <= x <= ACTIVATION_BOUND:
        raise _fail(field, f"activation {x} outside [-10, 10]")
    return x


def _build(raw: Mapping, path: Path) -> Domain:
    _check_keys(raw, _TOP_LEVEL, "")
    meta = _table(raw, "domain", "domain")
    _check_keys(meta, ("name", "description"), "domain")
    tasks_raw = _table(raw, "tasks", "tasks")
    if not tasks_raw:
        raise _fail("tasks", "at least one task is needed")
    desires_raw = _table(raw, "desires", "desires")
    _check_keys(desires_raw, ("names",), "desires")
    desires = desires_raw.get("names", ())
    if not isinstance(desires, list) or not desires or not all(isinstance(d, str)
                                                               for d in desires):
        raise _fail("desires.names", "a list of desire names is needed")
    if len(set(desires)) != len(desires):
        raise _fail("desires.names", f"{desires!r}: each desire name once")
    desires = tuple(desires)
    tasks = tuple(tasks_raw)
    targets, task_desire = [], []
    for name, spec in tasks_raw.items():
        field = f"tasks.{name}"
        if not isinstance(spec, Mapping):
            raise _fail(field, "must be a table {target, desire}")
        _check_keys(spec, ("target", "desire", "abbreviation"), field)
        if not isinstance(spec.get("abbreviation", name), str) or not spec.get("abbreviation",
                                                                                name):
            raise _fail(field + ".abbreviation", "a short name (a non-empty string) is needed")
        if not isinstance(spec.get("target"), str):
            raise _fail(field + ".target", "a target name is needed")
        if spec.get("desire") not in desires:
            raise _fail(field + ".desire", f"unknown desire {spec.get('desire')!r}; valid "
                        f"choices are {', '.join(desires)}")
        targets.append(spec["target"])
        task_desire.append(desires.index(spec["desire"]))
    if len(set(targets)) != len(targets):
        raise _fail("tasks", "each task needs its own target (one ground concept per target)")

    n_t, n_d = len(tasks), len(desires)
    redundancy = np.zeros((n_t, n_t))
    redundancy_raw = raw.get("redundancy", {})
    if not isinstance(redundancy_raw, Mapping):
        raise _fail("redundancy", "must be a table {sets} (or {pairs})")
    _check_keys(redundancy_raw, ("pairs", "sets"), "redundancy")
    # `sets`: lists of two or more tasks that all result in the same (r = 1 between every
    # two members), or tables {name, tasks} that also name the set (records and summaries
    # speak of a set by its name; default: its tasks' abbreviations joined by "/");
    # `pairs`: sets of two (the older form). A task is in one set at most.
    abbreviations = {name: spec.get("abbreviation", name) for name, spec in tasks_raw.items()}
    redundancy_sets: list[tuple[int, ...]] = []
    set_names: list[str] = []
    for key in ("pairs", "sets"):
        groups = redundancy_raw.get(key, [])
        if not isinstance(groups, list):
            raise _fail(f"redundancy.{key}", f"{groups!r}: a list of lists of task names")
        for i, group in enumerate(groups):
            field = f"redundancy.{key}[{i}]"
            set_name = None
            if isinstance(group, Mapping):
                _check_keys(group, ("name", "tasks"), field)
                set_name = group.get("name")
                if not isinstance(set_name, str) or not set_name:
                    raise _fail(field + ".name", f"{set_name!r}: a set name is needed")
                if set_name in set_names:
                    raise _fail(field + ".name", f"{set_name!r}: each set name once")
                group = group.get("tasks")
            if (not isinstance(group, list) or len(group) < 2
                    or (key == "pairs" and len(group) != 2) or len(set(group)) != len(group)):
                raise _fail(field, f"{group!r}: {'two' if key == 'pairs' else 'two or more'} "
                            "different task names are needed")
            for t in group:
                if t not in tasks:
                    raise _fail(field, f"unknown task {t!r}; valid choices are "
                                f"{', '.join(tasks)}")
            members = tuple(tasks.index(t) for t in group)
            for other in redundancy_sets:
                shared = set(members) & set(other)
                if shared:
                    raise _fail(field, f"task {tasks[min(shared)]} is in two redundancy sets "
                                "(merge them into one)")
            redundancy_sets.append(members)
            set_names.append(set_name or "/".join(abbreviations[t] for t in group))
            for a in members:
                for b in members:
                    if a != b:
                        redundancy[a, b] = 1.0

    initial = _table(raw, "initial", "initial")
    _check_keys(initial, ("intentions", "desires"), "initial")
    parameters: dict[str, dict[str, Parameter]] = {"initial": {}}

    def initial_vector(kind: str, names: tuple[str, ...]) -> np.ndarray:
        table = _table(initial, kind, f"initial.{kind}")
        _check_keys(table, names, f"initial.{kind}")
        out = np.zeros(len(names))
        for i, n in enumerate(names):
            if n not in table:
                raise _fail(f"initial.{kind}.{n}", "missing initial activation")
            p = _parameter(table[n], f"initial.{kind}.{n}", f"initial.{kind}.{n}")
            out[i] = _activation(p.value, f"initial.{kind}.{n}")
            parameters["initial"][p.name] = p
        return out

    i0 = initial_vector("intentions", tasks)
    d0 = initial_vector("desires", desires)

    kinds = {"task": tasks, "desire": desires}
    own_desire = np.zeros((n_t, n_d))
    own_desire[np.arange(n_t), task_desire] = 1.0
    # Which entries of each class exist (its connection structure); an entry outside it,
    # written in `rows`, is an error naming the `[links]` form that expresses it.
    structure = {
        "intention_intention": 1.0 - np.eye(n_t),
        "desire_intention": own_desire, "desire_trigger": own_desire,
        "belief_intention_redundant": redundancy, "belief_bar_intention_redundant": redundancy,
        "belief_bar_desire": own_desire.T,
    }
    link_form = {"intention_intention": ("I", "I"), "desire_intention": ("I", "D"),
                 "desire_trigger": ("I", "D"), "belief_intention_redundant": ("I", "B"),
                 "belief_bar_intention_redundant": ("I", "Bbar"),
                 "belief_bar_desire": ("D", "Bbar")}
    coeffs_raw = _table(raw, "coefficients", "coefficients")
    _check_keys(coeffs_raw, tuple(_COEFFICIENTS), "coefficients")
    parameters["coefficients"] = {}
    arrays = {}
    for cname, (row_kind, col_kind, sign) in _COEFFICIENTS.items():
        field = f"coefficients.{cname}"
        spec = coeffs_raw.get(cname)
        if not isinstance(spec, Mapping):
            raise _fail(field, "missing table {value, unit, why[, rows]}")
        _check_keys(spec, ("value", "unit", "why", "rows"), field)
        p = _parameter({k: spec.get(k) for k in ("value", "unit", "why")}, field, cname)
        parameters["coefficients"][cname] = p
        rows = kinds[row_kind]
        cols = kinds[col_kind] if col_kind else None
        arr = np.full((len(rows), len(cols)) if cols else (len(rows),), p.value)
        rows_raw = spec.get("rows", {})
        if not isinstance(rows_raw, Mapping):
            raise _fail(f"{field}.rows", f"{rows_raw!r}: a table of {row_kind} names "
                        f"({', '.join(rows)})")
        for rname, rspec in rows_raw.items():
            rfield = f"{field}.rows.{rname}"
            if rname not in rows:
                raise _fail(rfield, f"unknown {row_kind}; valid choices are {', '.join(rows)}")
            r = rows.index(rname)
            if not isinstance(rspec, Mapping):  # one number: the whole row
                arr[r] = _number(rspec, rfield)
                continue
            if cols is None:
                raise _fail(rfield, "must be a number")
            for cname2, v in rspec.items():
                if cname2 not in cols:
                    raise _fail(f"{rfield}.{cname2}",
                                f"unknown {col_kind}; valid choices are {', '.join(cols)}")
                c = cols.index(cname2)
                mask = structure.get(cname)
                if mask is not None and not mask[r, c]:
                    row_kind_, col_kind_ = link_form[cname]
                    raise _fail(f"{rfield}.{cname2}", f"not a link of {cname} (it would be "
                                f"dropped); write it as [links.\"{row_kind_}.{rname}\"] "
                                f"\"{col_kind_}.{cname2}\" = {{value, unit, why}}")
                arr[r, c] = _number(v, f"{rfield}.{cname2}")
        _check_sign(arr if cname not in structure else arr[structure[cname] > 0], sign, field)
        arrays[cname] = arr

    # Connection structure: which entries of each class exist at all.
    not_self = 1.0 - np.eye(n_t)
    serves = own_desire.T  # (D, T): task t serves desire d
    coefficients = Coefficients(
        intention_self=arrays["intention_self"],
        commitment=arrays["intention_commitment"],
        sigma=arrays["intention_intention"] * not_self,
        desire=arrays["desire_intention"] * own_desire,
        trigger=arrays["desire_trigger"] * own_desire,
        belief=np.diag(arrays["belief_intention_own"])
        + arrays["belief_intention_redundant"] * redundancy,
        belief_bar=np.diag(arrays["belief_bar_intention_own"])
        + arrays["belief_bar_intention_redundant"] * redundancy,
        redundancy=redundancy,
        ground=arrays["ground_intention"],
        desire_self=arrays["desire_self"],
        belief_bar_desire=arrays["belief_bar_desire"] * serves,
    )
    parameters["links"] = _links(raw.get("links", {}), coefficients, tasks, desires,
                                 tuple(targets), task_desire, redundancy)

    for section, names in _SECTIONS.items():
        table = _table(raw, section, section)
        _check_keys(table, names, section)
        parameters[section] = {}
        for n in names:
            if n not in table:
                raise _fail(f"{section}.{n}", "missing parameter")
            parameters[section][n] = _parameter(table[n], f"{section}.{n}", f"{section}.{n}")
    for section, names in _OPTIONAL_SECTIONS.items():
        if section not in raw:
            continue
        table = _table(raw, section, section)
        _check_keys(table, names, section)
        parameters[section] = {}
        for n in names:
            if n not in table:
                raise _fail(f"{section}.{n}", "missing parameter")
            parameters[section][n] = _parameter(table[n], f"{section}.{n}", f"{section}.{n}")
            if parameters[section][n].value <= 0:
                raise _fail(f"{section}.{n}", f"{parameters[section][n].value:g}: must be > 0")
    if parameters["learning"]["gamma"].value <= 1.0:
        raise _fail("learning.gamma", f"{parameters['learning']['gamma'].value} must be > 1 "
                    "(eq. 6 strengthens links)")
    if parameters["learning"]["c1"].value <= 0.0:
        raise _fail("learning.c1", "must be > 0 (eq. 4 scaling constant)")
    if parameters["cognition"]["activation_bound"].value != ACTIVATION_BOUND:
        raise _fail("cognition.activation_bound", "must be 10 (the paper's range [-10, 10])")
    for section, names in (("cognition", ("dt", "epsilon", "radius_of_perception",
                                          "ground_decay_time")),
                           ("navigation", ("speed", "heading_gain", "max_turn_rate",
                                           "waypoint_radius", "service_request_radius",
                                           "repeller_range", "repeller_window_margin",
                                           "replan_period", "stop_distance", "braking_time",
                                           "reverse_speed"))):
        for n in names:
            if parameters[section][n].value <= 0:
                raise _fail(f"{section}.{n}", f"{parameters[section][n].value:g}: must be > 0")
    for section, n in (("deliberation", "tie_margin"), ("deliberation", "level_step"),
                       ("deliberation", "distance_weight"), ("cognition", "ground_boost"),
                       ("navigation", "attractor_strength"), ("navigation", "repeller_window"),
                       ("navigation", "repeller_weight"), ("navigation", "replan_hysteresis")):
        if parameters[section][n].value < 0:
            raise _fail(f"{section}.{n}", f"{parameters[section][n].value:g}: must be >= 0")
    for n in ("top_level", "precluded_level"):
        _activation(parameters["deliberation"][n].value, f"deliberation.{n}")
    substeps = parameters["navigation"]["heading_substeps"].value
    if substeps != int(substeps) or not 1 <= substeps <= 1000:
        raise _fail("navigation.heading_substeps", f"{substeps:g}: a whole number 1..1000")
    from hdca_mj.agent import stability
    problem = stability.check(coefficients, parameters["cognition"]["dt"].value, tasks,
                              desires)
    if problem:
        raise DomainError(problem)

    try:
        default_mechanisms = _mechanisms.parse(raw.get("mechanisms", {}), "mechanisms")
    except ValueError as e:
        raise DomainError(str(e)) from None
    agents = {}
    for aname, spec in _table(raw, "agents", "agents").items():
        field = f"agents.{aname}"
        keys = ("deliberation", "distance_bias", "minimal_effort", "learning", "mechanisms")
        if not isinstance(spec, Mapping):
            raise _fail(field, "must be a table")
        _check_keys(spec, keys, field)
        for k in keys[:3]:
            if not isinstance(spec.get(k), bool):
                raise _fail(f"{field}.{k}", "must be true or false")
        learning = spec.get("learning", [])
        if not isinstance(learning, list) or any(x not in LEARNING_KINDS for x in learning):
            raise _fail(f"{field}.learning",
                        f"{learning!r}: a list of {', '.join(LEARNING_KINDS)}")
        if (spec["distance_bias"] or spec["minimal_effort"]) and not spec["deliberation"]:
            raise _fail(field, "distance_bias and minimal_effort are deliberative rules: "
                        "they need deliberation = true")
        try:
            mech = _mechanisms.parse(spec.get("mechanisms", {}), f"{field}.mechanisms",
                                     default_mechanisms)
        except ValueError as e:
            raise DomainError(str(e)) from None
        if mech.graded_ground and "graded_ground" not in parameters:
            raise _fail(f"{field}.mechanisms.graded_ground", "needs the domain's "
                        "[graded_ground] parameters (length_scale, settle_time, "
                        "learning_scale)")
        agents[aname] = AgentKind(aname, spec["deliberation"], spec["distance_bias"],
                                  spec["minimal_effort"], tuple(learning), mech)
    if not agents:
        raise _fail("agents", "at least one agent kind is needed")

    world_beliefs = _world_beliefs(raw.get("world_beliefs", {}), parameters)
    return Domain(name=str(meta.get("name", path.stem)), path=path, tasks=tasks,
                  targets=tuple(targets), desires=desires, task_desire=tuple(task_desire),
                  redundancy_sets=tuple(redundancy_sets),
                  redundancy_set_names=tuple(set_names), abbreviations=abbreviations,
                  initial_intentions=i0, initial_desires=d0, coefficients=coefficients,
                  parameters=parameters, agents=agents, world_beliefs=world_beliefs)


def _world_beliefs(raw: Any, parameters: dict) -> dict[str, WorldBelief]:
    """`[world_beliefs.NAME]` tables: {description, refusal, deliberation, intention,
    hold (optional)}; their {value, unit, why} entries join `parameters["world_beliefs"]`."""
    if not isinstance(raw, Mapping):
        raise _fail("world_beliefs", "must be a table of belief tables")
    out: dict[str, WorldBelief] = {}
    params = parameters.setdefault("world_beliefs", {})
    for name, spec in raw.items():
        field = f"world_beliefs.{name}"
        if not isinstance(spec, Mapping):
            raise _fail(field, "must be a table {description, refusal, deliberation, "
                        "intention, hold}")
        _check_keys(spec, ("description", "refusal", "deliberation", "intention", "hold"),
                    field)
        if spec.get("refusal") not in REFUSAL_REASONS:
            raise _fail(f"{field}.refusal", f"{spec.get('refusal')!r}: valid choices are "
                        f"{', '.join(REFUSAL_REASONS)}")
        if spec.get("deliberation") not in WORLD_BELIEF_DELIBERATION:
            raise _fail(f"{field}.deliberation", f"{spec.get('deliberation')!r}: valid "
                        f"choices are {', '.join(WORLD_BELIEF_DELIBERATION)}")
        if any(b.refusal == spec["refusal"] for b in out.values()):
            raise _fail(f"{field}.refusal", f"{spec['refusal']!r}: one belief per refusal")
        if "intention" not in spec:
            raise _fail(f"{field}.intention", "missing parameter")
        intention = _parameter(spec["intention"], f"{field}.intention", f"{field}.intention")
        if intention.value > 0:
            raise _fail(f"{field}.intention", f"{intention.value:g}: must be <= 0 (a task "
                        "believed impossible for now is not driven up by it)")
        params[f"{name}.intention"] = intention
        hold = None
        if "hold" in spec:
            p = _parameter(spec["hold"], f"{field}.hold", f"{field}.hold")
            if p.value <= 0:
                raise _fail(f"{field}.hold", f"{p.value:g}: must be > 0 s")
            params[f"{name}.hold"] = p
            hold = p.value
        out[name] = WorldBelief(name, spec["refusal"], spec["deliberation"], intention.value,
                                hold)
    return out


def _check_sign(arr: np.ndarray, sign: str, field: str) -> None:
    bad = {
        "neg": arr >= 0,
        "nonneg": arr < 0,
        "nonpos": arr > 0,
        "trigger": (arr != 0) & (arr != 1),
    }[sign]
    if np.any(bad):
        raise _fail(field, f"{arr[bad].flat[0]} {_SIGN_TEXT[sign]}")


_LINK_SIGN_TEXT = {
    "neg": "must be < 0 (paper, 2.2: {})",
    "nonneg": "must be >= 0 (paper, 2.2: {})",
}


def _links(raw: Any, k: Coefficients, tasks: tuple, desires: tuple, targets: tuple,
           task_desire: list, redundancy: np.ndarray) -> dict[str, Parameter]:
    """Eq. 1's links of `[links]`, written into `k` in place; returns them as parameters.

    `[links."ROW"] SOURCE = {value, unit, why}`: SOURCE's activation feeds dROW/dt with this
    coefficient, replacing the entry a coefficient class gave it. Rows: I.<task>, D.<desire>;
    sources of an intention: I.<other task> (sigma, times PF), D.<desire> (trigger 1),
    B.<task>, Bbar.<task> (eq. 5's bracket applies within a redundancy set), G.<target>; of a
    desire: B.<task>, Bbar.<task>, I.<task>. Any other link is an error naming it; the
    paper's signs (section 2.2) are checked where it states them: an intention inhibits every
    other (< 0), a task's "done" belief inhibits its intention (< 0), a task's own desire
    excites it (>= 0)."""
    if not isinstance(raw, Mapping):
        raise _fail("links", 'must be a table of rows [links."I.Task"] / [links."D.desire"]')
    names = {"I": tasks, "B": tasks, "Bbar": tasks, "D": desires, "G": targets}
    rows_valid = [f"I.{t}" for t in tasks] + [f"D.{d}" for d in desires]
    out: dict[str, Parameter] = {}

    def split(text: str, kinds: tuple, field: str) -> tuple[str, int]:
        kind, _, name = str(text).partition(".")
        valid = ", ".join(f"{x}.<{'task' if x in ('I', 'B', 'Bbar') else 'desire' if x == 'D' else 'target'}>"
                          for x in kinds)
        if kind not in kinds:
            raise _fail(field, f"{text!r} cannot be linked here; valid choices are {valid}")
        if name not in names[kind]:
            raise _fail(field, f"unknown {kind} element {name!r}; valid choices are "
                        f"{', '.join(f'{kind}.{n}' for n in names[kind])}")
        return kind, names[kind].index(name)

    for row, sources in raw.items():
        rfield = f'links."{row}"'
        kind_r, _, _ = str(row).partition(".")
        if kind_r not in _LINK_SOURCES:
            raise _fail(rfield, f"{row!r}: nothing feeds this derivative (beliefs change only "
                        "by resets, ground concepts by perception); valid rows are "
                        f"{', '.join(rows_valid)}")
        kind_r, a = split(row, ("I", "D"), rfield)
        if not isinstance(sources, Mapping):
            raise _fail(rfield, "must be a table SOURCE = {value, unit, why}")
        for source, spec in sources.items():
            field = f'{rfield}."{source}"'
            kind_s, b = split(source, _LINK_SOURCES[kind_r], field)
            p = _parameter(spec, field, f"links.{row}.{source}")
            v = p.value
            sign = None
            if kind_r == "I":
                if kind_s == "I":
                    if a == b:
                        raise _fail(field, "an intention's own term is its self term "
                                    "(coefficients.intention_self, intention_commitment)")
                    sign = ("neg", "every intention inhibits every other")
                    k.sigma[a, b] = v
                elif kind_s == "D":
                    if task_desire[a] == b:
                        sign = ("nonneg", "a desire excites its own tasks' intentions")
                    k.desire[a, b] = v
                    k.trigger[a, b] = 1.0
                elif kind_s == "B":
                    if a == b:
                        sign = ("neg", "a task's done belief inhibits its intention")
                    elif redundancy[a, b]:
                        sign = ("neg", "eq. 5: a done redundant task inhibits the others")
                    k.belief[a, b] = v
                elif kind_s == "Bbar":
                    k.belief_bar[a, b] = v
                else:  # G
                    if a == b:
                        k.ground[a] = v
                    else:
                        k.ground_cross[a, b] = v
            else:
                if kind_s == "I":
                    k.intention_desire[a, b] = v
                elif kind_s == "B":
                    k.belief_desire[a, b] = v
                else:
                    k.belief_bar_desire[a, b] = v
            if sign is not None:
                bad = v >= 0 if sign[0] == "neg" else v < 0
                if bad:
                    raise _fail(field, f"{v:g} " + _LINK_SIGN_TEXT[sign[0]].format(sign[1]))
            out[p.name] = p
    return out
