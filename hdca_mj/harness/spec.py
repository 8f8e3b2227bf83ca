"""Experiment files: their schema, loading and validation (experiments/README.md).

An experiment file (experiments/NAME.toml) names the learning method (hebbian, bi or hbi),
the agents compared, the training start and route, the test starts, seeds, and the domain
overrides (initial activations, learning constants) of that experiment; `base = "NAME"` lays
the file over another. `load_experiment` validates a file in full (every start against the
world, the domain with its overrides, the claims) and gives an `Experiment`; `with_cases`
makes one experiment per case. Also here: a start's identity in file names (`run_key`) and
in JSON (`jsonable`).
"""
from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field

from hdca_mj import rollout
from hdca_mj.agent.domain import Domain, DomainError, load_domain, read_toml
from hdca_mj.harness.claims import ClaimSpec
from hdca_mj.util.resources import data_dir
from hdca_mj.util.schema import FiniteFloat, Strict, parse
from hdca_mj.util.toml import deep_merge

METHODS = ("hebbian", "bi", "hbi")


@dataclasses.dataclass
class Experiment:
    name: str
    path: Path
    section: str
    description: str
    variant: str
    method: str
    learner: str
    agents: tuple[str, ...]
    train_start: Any
    route: list | None
    max_training_runs: int
    test_starts: tuple
    extra_starts: tuple           # reported without a threshold (e.g. hallway midpoints)
    seeds: tuple[int, ...]
    extra_seeds: tuple[int, ...]
    time_limit: float
    domain_overrides: dict
    domain: Domain
    claims: tuple = ()            # ClaimSpec, in file order (hdca_mj.harness.claims)
    sources: tuple = ()           # the experiment file, then its bases (provenance)
    events: tuple = ()            # world events of every test run (hdca_mj.suite.events)
    cases: tuple = ()             # (name, description, events): one experiment each
    case: str = ""                # the case this experiment is (`with_cases`)
    world: str | None = None      # the world's manifest (None: the paper's office)
    domain_path: str | None = None  # the domain file (None: tasks/office_errands.toml)
    # The graded_ground extension's demonstrations (training, before the learner's runs):
    # the demonstrating agent kind and its starts (never a test start).
    demonstrator: str | None = None
    demonstration_starts: tuple = ()


def experiment_path(name_or_path: str | Path) -> Path:
    """A shipped experiment's file (a name such as "hbi", or "ablations/hbi_no_bi"), or the
    path given (anything ending in .toml, or an existing file). A folder named like an
    experiment (an output folder `hdca experiment hbi --out hbi` made) is not a path to
    it: the name wins."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.is_file():
        return p
    return data_dir("experiments") / f"{name_or_path}.toml"


def available_experiments() -> list[str]:
    """The shipped experiments of one courier (team experiments, with a `[team]` table,
    are `hdca_mj.harness.team`'s)."""
    return sorted(p.stem for p in data_dir("experiments").glob("*.toml")
                  if not is_team_experiment(p))


def is_team_experiment(name_or_path: str | Path) -> bool:
    """True if the experiment file has a `[team]` table, a team experiment
    (`hdca_mj.harness.team`; unreadable files: False, their own loader says why)."""
    try:
        with open(experiment_path(name_or_path), "rb") as f:
            return "team" in tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError):
        return False


class _ExperimentTable(Strict):
    section: str = ""
    variant: str = ""       # a short label (ablations: what is switched off)
    method: Literal["hebbian", "bi", "hbi"]
    description: str = ""
    learner: str
    agents: list[str] = Field(min_length=1)
    # The world (a shipped world's name or a manifest / MJCF path relative to this file) and
    # the domain file (a name in tasks/ or a path relative to this file); default: the office.
    world: str | None = None
    domain: str | None = None


class _TrainingTable(Strict):
    start: Any
    route: Any = None
    max_runs: int = Field(40, ge=1)
    # The graded_ground extension: an agent kind (AR) whose deliberations, one run from
    # each of `demonstration_starts`, train the learner's graded ground links.
    demonstrator: str | None = None
    demonstration_starts: Any = None


class _TestingTable(Strict):
    starts: Any = "intersections"
    extra_starts: Any = Field(default_factory=list)
    seeds: list[Annotated[int, Field(ge=0)]] = Field(default_factory=lambda: [0], min_length=1)
    # The seeds of the extra starts (default: `seeds`).
    extra_seeds: list[Annotated[int, Field(ge=0)]] | None = Field(None, min_length=1)
    time_limit: FiniteFloat = Field(rollout.DEFAULT_TIME_LIMIT, gt=0)


class _CaseTable(Strict):
    description: str = ""
    events: list[dict[str, Any]] = Field(min_length=1)


class _ExperimentFile(Strict):
    base: str | None = None   # resolved before parsing (`_with_base`)
    experiment: _ExperimentTable
    training: _TrainingTable
    testing: _TestingTable = Field(default_factory=_TestingTable)
    domain: dict[str, Any] = Field(default_factory=dict)
    claims: list[ClaimSpec] = Field(default_factory=list)
    # World events of the test runs (training runs have none), and named cases, each
    # adding its own events: an experiment with cases runs once per case.
    events: list[dict[str, Any]] = Field(default_factory=list)
    cases: dict[str, _CaseTable] = Field(default_factory=dict)


def _events(raw: list, field: str, path: Path, world=None) -> tuple:
    from hdca_mj.suite import courier
    try:
        return courier.parse_events(raw, field, world)
    except ValueError as e:
        raise DomainError(f"{path}: {e}") from None


def with_cases(exp: "Experiment") -> list["Experiment"]:
    """An experiment with cases as one experiment per case (named NAME.CASE, its events
    after the file's); an experiment without cases as itself."""
    if not exp.cases:
        return [exp]
    return [dataclasses.replace(
        exp, name=f"{exp.name}.{name}", case=name, cases=(), events=exp.events + events,
        description=f"{exp.description} Case {name}: {description}".strip())
        for name, description, events in exp.cases]


def _start(s: Any, field: str, path: Path, world) -> Any:
    """One start or route point: an intersection name or an [x, y] point in a hallway."""
    names = world.start_names()
    if isinstance(s, str) and s in world.intersections:
        return s
    if (isinstance(s, list) and len(s) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in s)):
        point = (float(s[0]), float(s[1]))
        from hdca_mj.suite.task import start_problem
        problem = start_problem(*point, rollout.world_physics(world.manifest))
        if problem:
            raise DomainError(f"{path}: {field}: {s!r}: {problem}; valid choices are {names} "
                              "or an [x, y] point in a hallway")
        return point
    raise DomainError(f"{path}: {field}: {s!r}: valid choices are {names} or [x, y]")


def _starts(value: Any, field: str, path: Path, world, allow_empty: bool = False) -> tuple:
    if value == "intersections":
        return tuple(world.intersections)
    if value == "midpoints":
        return world.midpoints()
    if not isinstance(value, list):
        raise DomainError(f"{path}: {field}: a list of starts, 'intersections' or 'midpoints'")
    if not value and not allow_empty:
        raise DomainError(f"{path}: {field}: []: at least one start is needed "
                          f"({world.start_names()}, [x, y], 'intersections' or 'midpoints')")
    return tuple(_start(s, f"{field}[{i}]", path, world) for i, s in enumerate(value))


def hallway_midpoints(world: Any = None) -> tuple:
    """The midpoint of every hallway segment of `world` (default: the office)."""
    from hdca_mj.suite.world import load_world
    return load_world(world).midpoints()


def _relative(value: str | None, path: Path, kind: str) -> str | None:
    """A world or domain named in an experiment file: a path relative to the file if one
    is there, else as given (a shipped name or a path)."""
    if value is None:
        return None
    candidate = path.parent / value
    return str(candidate.resolve()) if candidate.is_file() else value


def domain_file(value: str | None) -> Path | None:
    """A domain given by name (a file tasks/NAME.toml) or path; None: the default."""
    if value is None:
        return None
    p = Path(value)
    if p.suffix == ".toml" or p.is_file():
        return p                       # load_domain names a missing or bad file
    p = data_dir("tasks") / f"{value}.toml"
    if not p.is_file():
        names = sorted(q.stem for q in data_dir("tasks").glob("*.toml"))
        raise DomainError(f"domain {value!r}: valid choices are {', '.join(names)} or a path "
                          "to a .toml file")
    return p


def _rename_deprecated_predicates(raw: dict, path: Path) -> None:
    """Claims that use a deprecated predicate name (claims.PREDICATE_ALIASES) load under the
    new name, with one line of warning."""
    from hdca_mj.harness.claims import PREDICATE_ALIASES
    from hdca_mj.util.deprecation import deprecated_in_file
    claims = raw.get("claims")
    if not isinstance(claims, list):
        return
    for i, c in enumerate(claims):
        if isinstance(c, dict) and c.get("predicate") in PREDICATE_ALIASES:
            new = PREDICATE_ALIASES[c["predicate"]]
            deprecated_in_file(f"{path}: claims[{i}].predicate: {c['predicate']!r} is "
                               f"deprecated, use {new!r}")
            c["predicate"] = new


def load_experiment(name_or_path: str | Path, world: str | None = None,
                    domain_path: str | None = None) -> Experiment:
    """Loads and validates an experiment file in full (every key, every start against the
    world, the domain with its overrides); errors name the file and the field. `world` and
    `domain_path` (the command line's --world, --domain) replace the file's own."""
    path = experiment_path(name_or_path)
    if not path.is_file():
        raise DomainError(f"experiment {str(name_or_path)!r}: valid choices are "
                          f"{', '.join(available_experiments())} or a path to a .toml file")
    sources: list[Path] = []
    raw = _with_base(read_toml(path, "experiment file"), path, sources=sources)
    _rename_deprecated_predicates(raw, path)
    spec = parse(_ExperimentFile, raw, str(path), DomainError)
    exp, train, test = spec.experiment, spec.training, spec.testing
    from hdca_mj.suite.world import WorldError, load_world
    world = world if world is not None else _relative(exp.world, path, "world")
    domain_path = (domain_path if domain_path is not None
                   else _relative(exp.domain, path, "domain"))
    try:
        world_spec = load_world(world)
    except WorldError as e:
        raise DomainError(f"{path}: experiment.world: {e}") from None
    world = str(world_spec.manifest)
    dpath = domain_file(domain_path)
    domain_path = None if dpath is None else str(dpath)
    overrides = raw.get("domain", {})
    domain = load_domain(dpath, overrides=overrides, overrides_source=f"{path} [domain]")
    try:
        rollout.check_domain_world(domain, world=world)
    except DomainError as e:
        raise DomainError(f"{path}: {e}") from None
    agents = tuple(exp.agents)
    for a in agents + (exp.learner,):
        try:
            domain.agent(a)
        except DomainError as e:
            raise DomainError(f"{path}: experiment: {e}") from None
    if len(set(agents)) != len(agents):
        raise DomainError(f"{path}: experiment.agents: {list(agents)}: each agent once")
    method = exp.method
    learner = domain.agent(exp.learner)
    needs = {"hebbian": ("hebbian",), "bi": ("bi",), "hbi": ("hebbian", "bi")}[method]
    # hbi trains the rules its learner has: both (the paper's AL), or one of them (an
    # ablation: HBI training runs and criterion with BI only or Hebbian only).
    fits = (set(learner.learning) <= set(needs) and learner.learning if method == "hbi"
            else tuple(sorted(learner.learning)) == tuple(sorted(needs)))
    if not fits:
        raise DomainError(f"{path}: experiment.learner: {learner.name} learns "
                          f"{list(learner.learning)}, method {method} trains {list(needs)}"
                          + (" (or one of them)" if method == "hbi" else ""))
    route = train.route
    if method == "hebbian":
        if not isinstance(route, list) or not route:
            raise DomainError(f"{path}: training.route: the Hebbian route is a list of "
                              "intersection names or [x, y] points")
        route = list(_starts(route, "training.route", path, world_spec))
    elif route is not None:
        raise DomainError(f"{path}: training.route: only the hebbian method drives a route")
    if isinstance(train.start, list):
        train_start = _start(train.start, "training.start", path, world_spec)
    elif train.start in world_spec.intersections:
        train_start = train.start
    else:
        raise DomainError(f"{path}: training.start: {train.start!r}: "
                          f"{world_spec.start_names()} or [x, y]")
    test_starts = _starts(test.starts, "testing.starts", path, world_spec)
    extra_starts = _starts(test.extra_starts, "testing.extra_starts", path, world_spec,
                           allow_empty=True)
    seen: dict[tuple, tuple] = {}
    for field, starts in (("testing.starts", test_starts),
                          ("testing.extra_starts", extra_starts)):
        for s in starts:
            # The same point by any spelling (a name, or its coordinates) is one start.
            xy = world_spec.intersections[s] if isinstance(s, str) else s
            point = (round(float(xy[0]), 9), round(float(xy[1]), 9))
            if point in seen:
                other, where = seen[point]
                also = f"as {jsonable(other)!r} " if jsonable(other) != jsonable(s) else ""
                raise DomainError(f"{path}: {field}: {jsonable(s)!r} appears twice (also "
                                  f"{also}in {where}): each start once")
            seen[point] = (s, field)
    if len(set(test.seeds)) != len(test.seeds):
        raise DomainError(f"{path}: testing.seeds: {list(test.seeds)}: each seed once")
    extra_seeds = tuple(test.extra_seeds) if test.extra_seeds is not None else tuple(test.seeds)
    if len(set(extra_seeds)) != len(extra_seeds):
        raise DomainError(f"{path}: testing.extra_seeds: {list(extra_seeds)}: each seed once")
    demonstrator, demo_starts = train.demonstrator, ()
    if (demonstrator is None) != (train.demonstration_starts is None):
        raise DomainError(f"{path}: training: demonstrator and demonstration_starts go "
                          "together (the graded_ground extension's demonstrations)")
    if demonstrator is not None:
        try:
            domain.agent(demonstrator)
        except DomainError as e:
            raise DomainError(f"{path}: training.demonstrator: {e}") from None
        if not learner.mechanisms.graded_ground:
            raise DomainError(f"{path}: training.demonstrator: the learner {learner.name} "
                              "does not have the graded_ground mechanism on")
        demo_starts = _starts(train.demonstration_starts, "training.demonstration_starts",
                              path, world_spec)
        tested = {run_key("", s, 0) for s in test_starts + extra_starts}
        for s in demo_starts:
            if run_key("", s, 0) in tested:
                raise DomainError(f"{path}: training.demonstration_starts: {jsonable(s)!r} "
                                  "is a test start: the learner must not see the test runs")
    from hdca_mj.harness import claims as claims_module
    try:
        claims_module.validate(spec.claims, tuple(exp.agents), learner.name, domain.tasks,
                               bool(extra_starts), str(path))
    except ValueError as e:
        raise DomainError(str(e)) from None
    events = _events(spec.events, "events", path, world)
    cases = tuple((name, case.description, _events(case.events, f"cases.{name}.events", path,
                                                   world))
                  for name, case in spec.cases.items())
    from hdca_mj.suite.requests import requests_of
    if (requests_of(events) or any(requests_of(c[2]) for c in cases)) and (
            "requests" not in domain.parameters):
        raise DomainError(f"{path}: events: requests (type requests) need the domain's "
                          f"[requests] section (intention = {{value, unit = \"1/s\", why}}); "
                          f"{domain.path} has none")
    return Experiment(
        events=events, cases=cases,
        name=path.stem, path=path, section=exp.section, description=exp.description,
        variant=exp.variant,
        method=method, learner=learner.name, agents=agents, train_start=train_start,
        route=route, max_training_runs=train.max_runs, test_starts=test_starts,
        extra_starts=extra_starts, seeds=tuple(test.seeds), extra_seeds=extra_seeds,
        time_limit=float(test.time_limit),
        domain_overrides=overrides, domain=domain,
        claims=tuple(claims_module.with_default(spec.claims, bool(extra_starts))),
        sources=tuple(sources), world=world, domain_path=domain_path,
        demonstrator=demonstrator, demonstration_starts=demo_starts)


def _with_base(raw: dict, path: Path, depth: int = 0, sources: list | None = None) -> dict:
    """An experiment file with `base = "NAME"` (an experiment name, or a path relative to the
    file) is that experiment's file with this file's tables merged over it (tables key by
    key, everything else replaced); the result has no `base`."""
    if sources is not None:
        sources.append(path)
    if "base" not in raw:
        return raw
    base = raw["base"]
    if not isinstance(base, str):
        raise DomainError(f"{path}: base: {base!r}: an experiment name "
                          f"({', '.join(available_experiments())}) or a path to a .toml file")
    if depth > 8:
        raise DomainError(f"{path}: base: {base!r}: more than 8 levels of base (a cycle?)")
    candidate = path.parent / base
    base_path = candidate if candidate.suffix == ".toml" and candidate.is_file() else \
        experiment_path(base)
    if not base_path.is_file():
        raise DomainError(f"{path}: base: {base!r}: valid choices are "
                          f"{', '.join(available_experiments())} or a path to a .toml file")
    base_raw = _with_base(read_toml(base_path, "experiment file"), base_path, depth + 1,
                          sources)
    return deep_merge(base_raw, {k: v for k, v in raw.items() if k != "base"})


def run_key(agent: str, start: Any, seed: int) -> str:
    """A test run's name in file names and result tables: AGENT__START__seedN."""
    s = start if isinstance(start, str) else f"{start[0]:g}_{start[1]:g}"
    return f"{agent}__{s}__seed{seed}"


def jsonable(start):
    """A start as JSON has it: an intersection name, or [x, y]."""
    return list(start) if isinstance(start, tuple) else start


def start_key(start):
    """A start read back from JSON as the experiment holds it (a point as a tuple): from a
    run record's label ("I12", "13.7,6.4"; `rollout.start_label`) or an [x, y] list (an
    experiment result's starts, and run records before hdca-run/2)."""
    if isinstance(start, str) and "," in start:
        return tuple(float(v) for v in start.split(","))
    return tuple(start) if isinstance(start, list) else start
