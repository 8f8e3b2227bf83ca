"""Domain files: tasks, targets, BDI elements, coefficients, initial activations, agent kinds.

A domain file (TOML, see `tasks/office_errands.toml` for the documented format) is loaded
into a `Domain`: names, and NumPy arrays laid out for the vectorised cognitive step. Loading
validates everything and fails with a `DomainError` whose one-line message names the field.

Validation is in two passes, as for world, experiment and sweep files: the file's schema
(`_DomainFile`, pydantic: unknown keys, types, {value, unit, why} parameters and their
ranges, the agent kinds' rules, the mechanism switches of hdca_mj.agent.mechanisms), then
`_build`, the meaning checks over the validated model (tasks against desires, redundancy
set membership, rows and links against tasks and desires, the signs the paper fixes, the
stability of the Euler step), each a small function.

Size: over 500 lines because the schema and the meaning checks of the whole file (its
coefficient classes, links and agent kinds) live here, beside the `Domain` they build.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping, Union

import numpy as np
from pydantic import Discriminator, Field, Tag, create_model, model_validator

from hdca_mj.agent.mechanisms import Mechanisms, Switches
from hdca_mj.util.resources import data_dir
from hdca_mj.util.schema import FiniteFloat, Strict, is_finite_real, parse, problem, rule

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
    from hdca_mj.util.hashing import digest
    domain.fingerprint = digest(raw)
    return domain


def _merge(base: Mapping, over: Mapping, field: str) -> dict:
    """Overrides laid over the domain file: the package's one merge (`util.toml.deep_merge`)
    with the domain's two rules: a key the file lacks is an error unless `_optional`, and a
    bare value over a {value, unit, why} parameter replaces only its value."""
    from hdca_mj.util.toml import deep_merge, keep_parameter_table

    def on_new(where, key, value, table):
        if _optional(where, key):     # a table a file may leave out: taken whole
            return value
        raise _fail(f"{where}.{key}" if where else key,
                    f"unknown field; valid choices are {', '.join(table)}")

    return deep_merge(base, over, on_new=on_new, on_leaf=keep_parameter_table, field=field)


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


# ------------------------------------------------------------------------------ the schema
class _Param(Strict):
    """A reconstructed parameter: its value, unit and the reason for the choice."""

    value: FiniteFloat
    unit: str
    why: str


def _param(test, text: str) -> Any:
    """A parameter whose value passes `test`; else `text`, formatted with the value."""
    return Annotated[_Param, rule(lambda p: test(p.value), lambda p: text.format(p.value))]


_Positive = _param(lambda v: v > 0, "{:g}: must be > 0")
_NonNegative = _param(lambda v: v >= 0, "{:g}: must be >= 0")
_Activation = _param(lambda v: -ACTIVATION_BOUND <= v <= ACTIVATION_BOUND,
                     "activation {} outside [-10, 10]")


def _tag(table: str, other: str):
    return Discriminator(lambda v: table if isinstance(v, Mapping) else other)


def _group(n: str, test) -> Any:
    """A redundancy set: `n` different task names."""
    return Annotated[list[str], rule(lambda g: test(len(g)) and len(set(g)) == len(g),
                                     lambda g: f"{g!r}: {n} different task names are needed")]


class _Meta(Strict):
    name: str | None = None
    description: str = ""


class _Task(Strict):
    target: str
    desire: str
    abbreviation: Annotated[str, rule(bool, "a short name (a non-empty string) is "
                                            "needed")] | None = None


class _Desires(Strict):
    names: Annotated[list[str], Field(min_length=1),
                     rule(lambda n: len(set(n)) == len(n), "{!r}: each desire name once".format)]


class _NamedSet(Strict):
    name: Annotated[str, rule(bool, "{!r}: a set name is needed".format)]
    tasks: _group("two or more", lambda n: n >= 2)


class _Redundancy(Strict):
    # `sets`: lists of two or more tasks that all result in the same (r = 1 between every
    # two members), or tables {name, tasks} that also name the set (records and summaries
    # speak of a set by its name; default: its tasks' abbreviations joined by "/");
    # `pairs`: sets of two (the older form). A task is in one set at most.
    pairs: list[_group("two", lambda n: n == 2)] = []
    sets: list[Annotated[Union[Annotated[_group("two or more", lambda n: n >= 2), Tag("list")],
                               Annotated[_NamedSet, Tag("table")]],
                         _tag("table", "list")]] = []


class _Initial(Strict):
    intentions: dict[str, _Activation]
    desires: dict[str, _Activation]


_Row = Annotated[Union[Annotated[FiniteFloat, Tag("number")],           # the whole row
                       Annotated[dict[str, FiniteFloat], Tag("table")]],  # column: value
                 _tag("table", "number")]


class _Coefficient(Strict):
    value: FiniteFloat
    unit: str
    why: str
    rows: dict[str, _Row] = {}


_Coefficients = create_model("_Coefficients", __base__=Strict,
                             **{name: (_Coefficient, ...) for name in _COEFFICIENTS})


class _Cognition(Strict):
    dt: _Positive
    epsilon: _Positive
    activation_bound: Annotated[_Param, rule(lambda p: p.value == ACTIVATION_BOUND,
                                             "must be 10 (the paper's range [-10, 10])")]
    radius_of_perception: _Positive
    ground_boost: _NonNegative
    ground_decay_time: _Positive


class _Deliberation(Strict):
    tie_margin: _NonNegative
    top_level: _Activation
    level_step: _NonNegative
    precluded_level: _Activation
    distance_weight: _NonNegative


class _Navigation(Strict):
    speed: _Positive
    heading_gain: _Positive
    attractor_strength: _NonNegative
    repeller_range: _Positive
    repeller_window: _NonNegative
    repeller_window_margin: _Positive
    repeller_weight: _NonNegative
    max_turn_rate: _Positive
    heading_substeps: _param(lambda v: v == int(v) and 1 <= v <= 1000,
                             "{:g}: a whole number 1..1000")
    waypoint_radius: _Positive
    replan_period: _Positive
    replan_hysteresis: _NonNegative
    service_request_radius: _Positive
    stop_distance: _Positive
    braking_time: _Positive
    reverse_speed: _Positive


class _Learning(Strict):
    c1: _param(lambda v: v > 0, "must be > 0 (eq. 4 scaling constant)")
    gamma: _param(lambda v: v > 1, "{} must be > 1 (eq. 6 strengthens links)")


class _Perception(Strict):
    recheck_range: _Param


class _Traffic(Strict):
    anticipation_time: _NonNegative
    passing_offset: _NonNegative
    passing_clearance: _NonNegative
    oncoming_angle: _param(lambda v: 0 <= v <= math.pi / 2, "{:g}: valid range is 0..pi/2 rad")
    lane_offset: _NonNegative
    lane_lookahead: _Positive
    yield_distance: _NonNegative
    yield_free: _NonNegative
    yield_angle: _param(lambda v: 0 <= v <= math.pi / 2, "{:g}: valid range is 0..pi/2 rad")
    deadlock_time: _Positive
    deadlock_progress: _Positive
    deadlock_distance: _Positive
    detour_time: _Positive
    wait_distance: _NonNegative
    park_when_finished: _param(lambda v: v in (0, 1), "{:g}: valid choices are 0, 1")
    intersection_radius: _NonNegative
    rest_pass_offset: _NonNegative
    rest_pass_distance: _NonNegative
    park_clearance: _NonNegative
    deadlock_span: _param(lambda v: v in (0, 1), "{:g}: valid choices are 0, 1")
    close_rest_gap: _param(lambda v: v in (0, 1), "{:g}: valid choices are 0, 1")
    anticipate_at_rest: _param(lambda v: v in (0, 1), "{:g}: valid choices are 0, 1")
    rest_pass_side: _param(lambda v: v in (0, 1), "{:g}: valid choices are 0, 1")
    escape_free: _NonNegative
    rest_pass_aside: _NonNegative
    receding_reach: _NonNegative
    overlap_bearing: _param(lambda v: v in (0, 1), "{:g}: valid choices are 0, 1")
    pass_covered_waypoint: _param(lambda v: v in (0, 1), "{:g}: valid choices are 0, 1")


class _Requests(Strict):
    intention: _Positive


class _RangeParam(Strict):
    """A range in m (> 0), or "always"."""

    value: Annotated[Any, rule(lambda v: v == "always" or (is_finite_real(v) and v > 0),
                               lambda v: f"{v!r}: a range in m > 0, or \"always\"")]
    unit: str
    why: str


class _Team(Strict):
    communication: _param(lambda v: v in (0, 1), "{:g}: valid choices are 0 (off), 1 (on)")
    communication_range: _RangeParam
    claimed_intention: _param(lambda v: v <= 0, "{:g}: must be <= 0 (a task a teammate "
                              "has taken is not driven up by it)")


class _GradedGround(Strict):
    length_scale: _Positive
    settle_time: _Positive
    learning_scale: _Positive


class _AgentKind(Strict):
    deliberation: bool
    distance_bias: bool
    minimal_effort: bool
    learning: list[Literal[LEARNING_KINDS]] = []
    mechanisms: Switches = Switches()

    @model_validator(mode="after")
    def _rules_need_deliberation(self):
        if (self.distance_bias or self.minimal_effort) and not self.deliberation:
            raise problem("distance_bias and minimal_effort are deliberative rules: they "
                          "need deliberation = true")
        return self


class _WorldBelief(Strict):
    description: str = ""
    refusal: Literal[REFUSAL_REASONS]
    deliberation: Literal[WORLD_BELIEF_DELIBERATION]
    intention: _param(lambda v: v <= 0, "{:g}: must be <= 0 (a task believed impossible "
                      "for now is not driven up by it)")
    hold: _param(lambda v: v > 0, "{:g}: must be > 0 s") | None = None


_SECTIONS = ("cognition", "deliberation", "navigation", "learning", "perception")


class _DomainFile(Strict):
    domain: _Meta
    tasks: dict[str, _Task] = Field(min_length=1)
    desires: _Desires
    redundancy: _Redundancy = _Redundancy()
    initial: _Initial
    coefficients: _Coefficients
    links: dict[str, dict[str, _Param]] = {}
    agents: dict[str, _AgentKind] = Field(min_length=1)
    mechanisms: Switches = Switches()
    world_beliefs: dict[str, _WorldBelief] = {}
    cognition: _Cognition
    deliberation: _Deliberation
    navigation: _Navigation
    learning: _Learning
    perception: _Perception
    # Optional: absent, the mechanism that needs it cannot be switched on.
    graded_ground: _GradedGround | None = None
    # Optional: several couriers in one world need it (hdca_mj/agent/traffic.py).
    traffic: _Traffic | None = None
    # Optional: requests over time need it (hdca_mj/agent/requests.py).
    requests: _Requests | None = None
    # Optional: team errands need it (hdca_mj/agent/team.py).
    team: _Team | None = None


def _parameter(p: _Param, name: str) -> Parameter:
    return Parameter(name, p.value, p.unit, p.why)


# ------------------------------------------------------------------- the meaning checks
def _build(raw: Mapping, path: Path) -> Domain:
    """The domain of a file's dict: its schema, then the checks of its meaning."""
    m = parse(_DomainFile, raw, "", DomainError)
    tasks, desires = tuple(m.tasks), tuple(m.desires.names)
    targets, task_desire = _task_links(m.tasks, desires)
    abbreviations = {name: t.abbreviation or name for name, t in m.tasks.items()}
    redundancy_sets, set_names = _redundancy_sets(m.redundancy, tasks, abbreviations)
    redundancy = np.zeros((len(tasks), len(tasks)))
    for members in redundancy_sets:
        for a in members:
            redundancy[a, [b for b in members if b != a]] = 1.0
    parameters: dict[str, dict[str, Parameter]] = {"initial": {}}
    i0 = _initial(m.initial.intentions, tasks, "intentions", parameters["initial"])
    d0 = _initial(m.initial.desires, desires, "desires", parameters["initial"])
    parameters["coefficients"] = {}
    coefficients = _coefficients(m.coefficients, tasks, desires, task_desire, redundancy,
                                 parameters["coefficients"])
    parameters["links"] = _links(m.links, coefficients, tasks, desires, tuple(targets),
                                 task_desire, redundancy)
    for section in (*_SECTIONS, "graded_ground", "traffic", "requests", "team"):
        if getattr(m, section) is not None:
            parameters[section] = {n: _parameter(p, f"{section}.{n}")
                                   for n, p in getattr(m, section)}
    if m.team is not None:        # "always" is an infinite range
        r = m.team.communication_range
        parameters["team"]["communication_range"] = Parameter(
            "team.communication_range", math.inf if r.value == "always" else r.value,
            r.unit, r.why)
    from hdca_mj.agent import stability
    problem_ = stability.check(coefficients, parameters["cognition"]["dt"].value, tasks,
                               desires)
    if problem_:
        raise DomainError(problem_)
    agents = _agents(m, "graded_ground" in parameters)
    world_beliefs = _world_beliefs(m.world_beliefs, parameters)
    return Domain(name=m.domain.name if m.domain.name is not None else path.stem, path=path,
                  tasks=tasks, targets=tuple(targets), desires=desires,
                  task_desire=tuple(task_desire), redundancy_sets=tuple(redundancy_sets),
                  redundancy_set_names=tuple(set_names), abbreviations=abbreviations,
                  initial_intentions=i0, initial_desires=d0, coefficients=coefficients,
                  parameters=parameters, agents=agents, world_beliefs=world_beliefs)


def _task_links(tasks: Mapping[str, _Task], desires: tuple) -> tuple[list, list]:
    """Each task's target (one per task) and the index of its desire."""
    for name, t in tasks.items():
        if t.desire not in desires:
            raise _fail(f"tasks.{name}.desire", f"unknown desire {t.desire!r}; valid choices "
                        f"are {', '.join(desires)}")
    targets = [t.target for t in tasks.values()]
    if len(set(targets)) != len(targets):
        raise _fail("tasks", "each task needs its own target (one ground concept per target)")
    return targets, [desires.index(t.desire) for t in tasks.values()]


def _redundancy_sets(r: _Redundancy, tasks: tuple, abbreviations: dict) -> tuple[list, list]:
    """The redundancy sets as tuples of task indices, and their names: every member a task,
    a task in one set at most, each name once."""
    groups = [(f"redundancy.pairs[{i}]", None, g) for i, g in enumerate(r.pairs)]
    groups += [(f"redundancy.sets[{i}]", *((g.name, g.tasks) if isinstance(g, _NamedSet)
                                           else (None, g))) for i, g in enumerate(r.sets)]
    sets: list[tuple[int, ...]] = []
    names: list[str] = []
    for field, name, group in groups:
        if name is not None and name in names:
            raise _fail(field + ".name", f"{name!r}: each set name once")
        for t in group:
            if t not in tasks:
                raise _fail(field, f"unknown task {t!r}; valid choices are {', '.join(tasks)}")
        members = tuple(tasks.index(t) for t in group)
        for other in sets:
            shared = set(members) & set(other)
            if shared:
                raise _fail(field, f"task {tasks[min(shared)]} is in two redundancy sets "
                            "(merge them into one)")
        sets.append(members)
        names.append(name or "/".join(abbreviations[t] for t in group))
    return sets, names


def _initial(table: Mapping[str, _Param], names: tuple, kind: str, out: dict) -> np.ndarray:
    """Initial activations, one per name (and into `out` as parameters)."""
    field = f"initial.{kind}"
    for key in table:
        if key not in names:
            raise _fail(f"{field}.{key}", f"unknown field; valid choices are {', '.join(names)}")
    vector = np.zeros(len(names))
    for i, n in enumerate(names):
        if n not in table:
            raise _fail(f"{field}.{n}", "missing initial activation")
        vector[i] = table[n].value
        out[f"{field}.{n}"] = _parameter(table[n], f"{field}.{n}")
    return vector


def _coefficients(m, tasks: tuple, desires: tuple, task_desire: list, redundancy: np.ndarray,
                  out: dict) -> Coefficients:
    """The coefficient classes as arrays in their connection structure (and into `out` as
    parameters); signs checked."""
    n_t, n_d = len(tasks), len(desires)
    own_desire = np.zeros((n_t, n_d))
    own_desire[np.arange(n_t), task_desire] = 1.0
    # Which entries of each class exist (its connection structure); an entry outside it,
    # written in `rows`, is an error naming the `[links]` form that expresses it.
    structure = {
        "intention_intention": (1.0 - np.eye(n_t), ("I", "I")),
        "desire_intention": (own_desire, ("I", "D")), "desire_trigger": (own_desire, ("I", "D")),
        "belief_intention_redundant": (redundancy, ("I", "B")),
        "belief_bar_intention_redundant": (redundancy, ("I", "Bbar")),
        "belief_bar_desire": (own_desire.T, ("D", "Bbar")),
    }
    kinds = {"task": tasks, "desire": desires}
    arrays = {}
    for cname, (row_kind, col_kind, sign) in _COEFFICIENTS.items():
        spec = getattr(m, cname)
        out[cname] = _parameter(spec, cname)
        mask, form = structure.get(cname, (None, None))
        arr = _coefficient_array(spec, f"coefficients.{cname}", cname, (row_kind, kinds[row_kind]),
                                 (col_kind, kinds.get(col_kind)), mask, form)
        _check_sign(arr if mask is None else arr[mask > 0], sign, f"coefficients.{cname}")
        arrays[cname] = arr
    not_self = 1.0 - np.eye(n_t)
    return Coefficients(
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
        belief_bar_desire=arrays["belief_bar_desire"] * own_desire.T,   # (D, T): t serves d
    )


def _coefficient_array(spec: _Coefficient, field: str, cname: str, row: tuple, col: tuple,
                       mask, form) -> np.ndarray:
    """One class's array: its value everywhere, then its `rows` (a number: the whole row;
    a table: column by column, inside the class's structure `mask`)."""
    (row_kind, rows), (col_kind, cols) = row, col
    arr = np.full((len(rows), len(cols)) if cols else (len(rows),), spec.value)
    for rname, rspec in spec.rows.items():
        rfield = f"{field}.rows.{rname}"
        if rname not in rows:
            raise _fail(rfield, f"unknown {row_kind}; valid choices are {', '.join(rows)}")
        r = rows.index(rname)
        if not isinstance(rspec, Mapping):
            arr[r] = rspec
            continue
        if cols is None:
            raise _fail(rfield, "must be a number")
        for cname2, v in rspec.items():
            if cname2 not in cols:
                raise _fail(f"{rfield}.{cname2}",
                            f"unknown {col_kind}; valid choices are {', '.join(cols)}")
            c = cols.index(cname2)
            if mask is not None and not mask[r, c]:
                raise _fail(f"{rfield}.{cname2}", f"not a link of {cname} (it would be "
                            f"dropped); write it as [links.\"{form[0]}.{rname}\"] "
                            f"\"{form[1]}.{cname2}\" = {{value, unit, why}}")
            arr[r, c] = v
    return arr


def _agents(m: _DomainFile, graded_parameters: bool) -> dict[str, AgentKind]:
    """The agent kinds, each kind's mechanisms over the file's `[mechanisms]`."""
    default = m.mechanisms.over()
    agents = {}
    for name, spec in m.agents.items():
        mech = spec.mechanisms.over(default)
        if mech.graded_ground and not graded_parameters:
            raise _fail(f"agents.{name}.mechanisms.graded_ground", "needs the domain's "
                        "[graded_ground] parameters (length_scale, settle_time, "
                        "learning_scale)")
        agents[name] = AgentKind(name, spec.deliberation, spec.distance_bias,
                                 spec.minimal_effort, tuple(spec.learning), mech)
    return agents


def _world_beliefs(beliefs: Mapping[str, _WorldBelief], parameters: dict
                   ) -> dict[str, WorldBelief]:
    """`[world_beliefs.NAME]` tables, one per refusal; their {value, unit, why} entries
    join `parameters["world_beliefs"]`."""
    out: dict[str, WorldBelief] = {}
    params = parameters.setdefault("world_beliefs", {})
    for name, spec in beliefs.items():
        field = f"world_beliefs.{name}"
        if any(b.refusal == spec.refusal for b in out.values()):
            raise _fail(f"{field}.refusal", f"{spec.refusal!r}: one belief per refusal")
        params[f"{name}.intention"] = _parameter(spec.intention, f"{field}.intention")
        if spec.hold is not None:
            params[f"{name}.hold"] = _parameter(spec.hold, f"{field}.hold")
        out[name] = WorldBelief(name, spec.refusal, spec.deliberation, spec.intention.value,
                                None if spec.hold is None else spec.hold.value)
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


def _links(raw: Mapping[str, Mapping[str, _Param]], k: Coefficients, tasks: tuple, desires: tuple, targets: tuple,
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
        for source, spec in sources.items():
            field = f'{rfield}."{source}"'
            kind_s, b = split(source, _LINK_SOURCES[kind_r], field)
            if kind_r == "I" and kind_s == "I" and a == b:
                raise _fail(field, "an intention's own term is its self term "
                            "(coefficients.intention_self, intention_commitment)")
            v = spec.value
            sign = _write_link(k, kind_r, kind_s, a, b, v, task_desire, redundancy)
            if sign is not None and (v >= 0 if sign[0] == "neg" else v < 0):
                raise _fail(field, f"{v:g} " + _LINK_SIGN_TEXT[sign[0]].format(sign[1]))
            p = _parameter(spec, f"links.{row}.{source}")
            out[p.name] = p
    return out


def _write_link(k: Coefficients, kind_r: str, kind_s: str, a: int, b: int, v: float,
                task_desire: list, redundancy: np.ndarray) -> tuple[str, str] | None:
    """Writes the link SOURCE (kind_s, b) -> ROW (kind_r, a) into `k`; returns the sign the
    paper fixes for it (rule, reason), None where it fixes none."""
    if kind_r == "D":
        {"I": k.intention_desire, "B": k.belief_desire,
         "Bbar": k.belief_bar_desire}[kind_s][a, b] = v
        return None
    if kind_s == "I":
        k.sigma[a, b] = v
        return "neg", "every intention inhibits every other"
    if kind_s == "D":
        k.desire[a, b] = v
        k.trigger[a, b] = 1.0
        return ("nonneg", "a desire excites its own tasks' intentions") \
            if task_desire[a] == b else None
    if kind_s == "B":
        k.belief[a, b] = v
        if a == b:
            return "neg", "a task's done belief inhibits its intention"
        return ("neg", "eq. 5: a done redundant task inhibits the others") \
            if redundancy[a, b] else None
    if kind_s == "Bbar":
        k.belief_bar[a, b] = v
    elif a == b:                      # G: the task's own target
        k.ground[a] = v
    else:
        k.ground_cross[a, b] = v
    return None
