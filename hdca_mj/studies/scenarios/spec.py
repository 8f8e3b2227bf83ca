"""Scenario files (experiments/scenarios/*.toml): their schema, the priority profiles and the
scenarios' experiment files.

A scenario file names a base experiment (its method, learner, agents, training length and
domain overrides), worlds (shipped or generated), a count of near-equal priority profiles, of
realizations and of test starts, a noise level and the claims, each a conjunction of
experiment claims. `load_scenarios` validates it in full before anything runs (one line
naming the file and the field); `ScenarioSpec.experiment_text` writes a scenario's
experiment file (the base experiment with the world, the profile and the starts laid over
it), which the harness then validates and runs as any experiment file.

Profiles: profile p of a domain is its initial intentions, each drawn uniform in
[mean - half_width, mean + half_width] (the mean of the domain file's own initial intentions)
from `numpy.random.default_rng([seed, p])`, in the domain's task order, rounded to
`resolution`: the same (seed, p) gives the same profile in every world of that domain.
Test starts: `starts` intersections of each world other than its training start, drawn from
`default_rng([seed, crc32(world key)])`, the same for every profile and realization of the
world (the comparisons are paired).
"""
from __future__ import annotations

import dataclasses
import zlib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from hdca_mj.agent.domain import DomainError, load_domain, read_toml
from hdca_mj.harness.claims import ClaimSpec
from hdca_mj.util.documented import DocumentedParameter, documented
from hdca_mj.util.resources import data_dir
from hdca_mj.util.schema import FiniteFloat, Strict, parse

PROFILE_PARAMETERS = {"half_width": "activation", "resolution": "activation"}
AUTO = "auto"


class ScenarioError(DomainError):
    """A scenario file that is not valid (one line naming the file and the field)."""


class _Documented(Strict):
    value: FiniteFloat
    unit: str
    why: str = Field(min_length=1)


class _Profile(Strict):
    half_width: _Documented
    resolution: _Documented


class _Generate(Strict):
    rows: int = Field(ge=2, le=20)
    cols: int = Field(ge=2, le=20)
    closed_fraction: float = Field(0.0, ge=0.0, lt=1.0)
    seed: int = Field(0, ge=0)
    random_targets: bool = False
    pitch: FiniteFloat = 6.0
    hallway_width: FiniteFloat = 2.0


class _World(Strict):
    world: str | None = None
    generate: _Generate | None = None
    domain: str | None = None
    train_start: Any = None
    time_limit: FiniteFloat | Literal["auto"] = 150.0


class _Part(Strict):
    """A part of a claim: an experiment claim without its id and text."""

    agent: str
    predicate: str
    other: str | None = None
    tasks: list[str] = Field(default_factory=list)
    without: list[str] = Field(default_factory=list)
    value: int | None = None
    seconds: float | None = None
    min: float | None = None
    max: float | None = None


class _Claim(Strict):
    id: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    claim: str
    paper: str = "-"
    all: list[_Part] = Field(min_length=1)


class _Table(Strict):
    description: str = ""
    experiment: str = "hbi"
    profiles: int = Field(ge=1, le=10_000)
    realizations: int = Field(ge=1, le=1_000)
    noise: Literal["numerical", "default"] = "numerical"
    starts: int = Field(ge=1)
    seeds: list[Annotated[int, Field(ge=0)]] = Field(default_factory=lambda: [0], min_length=1)
    seed: int = Field(0, ge=0)


class _File(Strict):
    scenarios: _Table
    profile: _Profile
    worlds: dict[str, _World] = Field(min_length=1)
    claims: list[_Claim] = Field(min_length=1)


@dataclasses.dataclass
class WorldPlan:
    """One world of a scenario file, resolved."""

    key: str
    manifest: str                 # the manifest's path (a generated world's under OUT/worlds)
    domain_path: str              # the domain file
    train_start: Any              # an intersection name or (x, y)
    test_starts: tuple            # intersection names
    time_limit: float
    time_limit_text: str          # how it was found
    generate: dict | None = None  # grid_world's arguments of a generated world
    tasks: tuple = ()             # the domain's tasks, in order
    sets: tuple = ()              # the domain's redundancy sets: ((name, (task, ...)), ...)
    mean: float = 0.0             # the mean of the domain file's initial intentions


@dataclasses.dataclass
class ScenarioSpec:
    path: Path
    description: str
    base: Path                    # the base experiment's file
    profiles: int
    realizations: int
    noise: str
    n_starts: int
    seeds: tuple
    seed: int
    half_width: float
    resolution: float
    worlds: dict                  # key -> _World (raw), then `plan_worlds` -> WorldPlan
    claims: list                  # _Claim
    max_training_runs: int
    agents: tuple

    @property
    def n_scenarios(self) -> int:
        return len(self.worlds) * self.profiles * self.realizations

    def runs_at_most(self) -> int:
        """Training (every run up to max_runs) and test runs of every scenario."""
        per = self.max_training_runs + len(self.agents) * self.n_starts * len(self.seeds)
        return self.n_scenarios * per

    def profile(self, plan: WorldPlan, p: int) -> dict[str, float]:
        """Profile p of the plan's domain: {task: initial intention}."""
        rng = np.random.default_rng([self.seed, p])
        raw = rng.uniform(plan.mean - self.half_width, plan.mean + self.half_width,
                          size=len(plan.tasks))
        step = self.resolution
        return {t: round(round(float(v) / step) * step, 10) for t, v in zip(plan.tasks, raw)}

    def experiment_text(self, plan: WorldPlan, p: int) -> str:
        """The TOML of scenario (plan's world, profile p): the base experiment with the world,
        the domain, the training start, the test starts and seeds, the time limit, the
        profile and the claims laid over it."""
        def v(x):
            if isinstance(x, str):
                return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
            if isinstance(x, bool):
                return "true" if x else "false"
            if isinstance(x, (list, tuple)):
                return "[" + ", ".join(v(y) for y in x) + "]"
            return repr(x)
        start = list(plan.train_start) if isinstance(plan.train_start, tuple) else plan.train_start
        lines = [f"# Scenario {plan.key}.p{p:02d} of {self.path} (written by hdca scenarios).",
                 f"base = {v(str(self.base))}", "",
                 "[experiment]", f"description = {v(f'Scenario: world {plan.key}, profile {p}')}",
                 f"world = {v(plan.manifest)}", f"domain = {v(plan.domain_path)}", "",
                 "[training]", f"start = {v(start)}", "",
                 "[testing]", f"starts = {v(list(plan.test_starts))}", "extra_starts = []",
                 f"seeds = {v(list(self.seeds))}", f"extra_seeds = {v(list(self.seeds))}",
                 f"time_limit = {v(float(plan.time_limit))}", "",
                 "[domain.initial.intentions]"]
        why = (f"profile {p} of {self.path.name}: uniform within +-{self.half_width:g} of the "
               f"domain's mean {plan.mean:g}, seed ({self.seed}, {p})")
        for task, value in self.profile(plan, p).items():
            lines.append(f"{task} = {{ value = {value!r}, unit = \"activation\", why = {v(why)} }}")
        for c in self.claims:
            for j, part in enumerate(c.all):
                lines += ["", "[[claims]]", f"id = {v(part_id(c.id, j))}",
                          f"claim = {v(c.claim)}", f"paper = {v(c.paper)}"]
                for key, val in part.model_dump(exclude_defaults=True).items():
                    lines.append(f"{key} = {v(val)}")
        return "\n".join(lines) + "\n"


def part_id(claim_id: str, j: int) -> str:
    """The experiment claim id of part j of a scenario claim."""
    return f"{claim_id}.{j}"


def scenario_name(world_key: str, p: int) -> str:
    return f"{world_key}.p{p:02d}"


def scenarios_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.is_file():
        return p
    return data_dir("experiments") / "scenarios" / f"{name_or_path}.toml"


def available() -> list[str]:
    return sorted(p.stem for p in (data_dir("experiments") / "scenarios").glob("*.toml"))


def documented_parameters(path: str | Path | None = None) -> list[DocumentedParameter]:
    """The [profile] entries of a scenario file (default: generalize.toml), in file order."""
    path = scenarios_path(path or "generalize")
    raw = read_toml(path, "scenario file")
    return documented({"profile": raw.get("profile", {})})


def load_scenarios(name_or_path: str | Path) -> ScenarioSpec:
    """Loads and checks a scenario file's own fields (the worlds and claims against their
    domains are checked by `plan_worlds`)."""
    from hdca_mj.harness.spec import experiment_path, load_experiment
    path = scenarios_path(name_or_path)
    if not path.is_file():
        raise ScenarioError(f"scenario file {str(name_or_path)!r}: valid choices are "
                            f"{', '.join(available())} or a path to a .toml file")
    raw = read_toml(path, "scenario file")
    spec = parse(_File, raw, str(path), ScenarioError)
    t, prof = spec.scenarios, spec.profile
    for key, unit in PROFILE_PARAMETERS.items():
        entry = getattr(prof, key)
        if entry.unit != unit:
            raise ScenarioError(f"{path}: profile.{key}.unit: {entry.unit!r}: valid choice is "
                                f"{unit!r}")
    if not prof.half_width.value >= 0:
        raise ScenarioError(f"{path}: profile.half_width.value: {prof.half_width.value}: a "
                            "number >= 0")
    if not prof.resolution.value > 0:
        raise ScenarioError(f"{path}: profile.resolution.value: {prof.resolution.value}: a "
                            "number > 0")
    if prof.resolution.value > prof.half_width.value > 0:
        raise ScenarioError(f"{path}: profile.resolution.value: {prof.resolution.value:g}: at "
                            f"most the half width ({prof.half_width.value:g}), or the profiles "
                            "take a few values only")
    if len(set(t.seeds)) != len(t.seeds):
        raise ScenarioError(f"{path}: scenarios.seeds: {t.seeds}: each seed once")
    ids = [c.id for c in spec.claims]
    for i, c in enumerate(spec.claims):
        if ids.index(c.id) != i:
            raise ScenarioError(f"{path}: claims[{i}].id: {c.id!r} appears twice: each id once")
    for key, w in spec.worlds.items():
        if (w.world is None) == (w.generate is None):
            raise ScenarioError(f"{path}: worlds.{key}: give either world (a name or a "
                                "manifest path) or generate (grid_world's arguments)")
        if not all(ch.isalnum() or ch in "_-" for ch in key):
            raise ScenarioError(f"{path}: worlds.{key}: a key of letters, digits, _ and -")
        if isinstance(w.time_limit, float) and not w.time_limit > 0:
            raise ScenarioError(f"{path}: worlds.{key}.time_limit: {w.time_limit}: seconds "
                                "> 0 or \"auto\"")
    base = experiment_path(t.experiment)
    if not base.is_file():
        from hdca_mj.harness.spec import available_experiments
        raise ScenarioError(f"{path}: scenarios.experiment: {t.experiment!r}: valid choices "
                            f"are {', '.join(available_experiments())} or a path to a .toml "
                            "file")
    try:
        exp = load_experiment(base)
    except DomainError as e:
        raise ScenarioError(f"{path}: scenarios.experiment: {e}") from None
    if exp.method == "hebbian":
        raise ScenarioError(f"{path}: scenarios.experiment: {t.experiment!r} trains on a "
                            "route of the office (method hebbian); valid choices are bi or "
                            "hbi experiments")
    return ScenarioSpec(
        path=path, description=t.description, base=base.resolve(), profiles=t.profiles,
        realizations=t.realizations, noise=t.noise, n_starts=t.starts, seeds=tuple(t.seeds),
        seed=t.seed, half_width=float(prof.half_width.value),
        resolution=float(prof.resolution.value), worlds=dict(spec.worlds),
        claims=list(spec.claims), max_training_runs=exp.max_training_runs, agents=exp.agents)


def _relative(value: str, path: Path) -> str:
    candidate = path.parent / value
    return str(candidate.resolve()) if candidate.is_file() else value


def plan_worlds(spec: ScenarioSpec, worlds_dir: Path) -> list[WorldPlan]:
    """Every world of the file resolved: generated worlds written to `worlds_dir` (the
    same arguments write the same files), the domain, the training start, the test starts
    drawn, the time limit; every claim part checked against the world's domain and the
    base experiment's agents. Raises ScenarioError naming the file and the field."""
    from hdca_mj import rollout, time_limit
    from hdca_mj.harness import claims as claims_module
    from hdca_mj.harness.spec import domain_file, load_experiment
    from hdca_mj.suite.world import WorldError, load_world
    base_exp = load_experiment(spec.base)
    plans = []
    for key, w in spec.worlds.items():
        where = f"{spec.path}: worlds.{key}"
        if w.generate is not None:
            from hdca_mj.suite.generate import grid_world
            try:
                g = w.generate.model_dump()
                manifest = grid_world(g.pop("rows"), g.pop("cols"), out_dir=worlds_dir,
                                      name=key, **g)
            except ValueError as e:
                raise ScenarioError(f"{where}.generate: {e}") from None
        else:
            manifest = _relative(w.world, spec.path)
        try:
            world = load_world(manifest)
        except WorldError as e:
            raise ScenarioError(f"{where}.world: {e}") from None
        try:
            dpath = domain_file(w.domain) if w.domain is not None else None
        except DomainError as e:
            raise ScenarioError(f"{where}.domain: {e}") from None
        dpath = dpath or (Path(base_exp.domain_path) if base_exp.domain_path
                          else data_dir("tasks") / "office_errands.toml")
        # The domain as the base experiment overrides it (learning constants), without a
        # profile: the profile's mean is that of the domain file's own intentions.
        file_domain = load_domain(dpath)
        domain = load_domain(dpath, overrides=base_exp.domain_overrides,
                             overrides_source=f"{spec.base} [domain]")
        try:
            rollout.check_domain_world(domain, world=str(world.manifest))
        except DomainError as e:
            raise ScenarioError(f"{where}: {e}") from None
        start = w.train_start if w.train_start is not None else world.showcase_start
        if isinstance(start, list) and len(start) == 2:
            start = (float(start[0]), float(start[1]))
        elif not (isinstance(start, str) and start in world.intersections):
            raise ScenarioError(f"{where}.train_start: {start!r}: valid choices are "
                                f"{world.start_names()} or [x, y]")
        pool = [s for s in world.intersections if s != start]
        if spec.n_starts > len(pool):
            raise ScenarioError(f"{spec.path}: scenarios.starts: {spec.n_starts}: the world "
                                f"{key} has {len(pool)} intersections besides its training "
                                "start")
        rng = np.random.default_rng([spec.seed, zlib.crc32(key.encode())])
        picked = sorted(rng.choice(len(pool), size=spec.n_starts, replace=False).tolist())
        tests = tuple(pool[i] for i in picked)
        if w.time_limit == AUTO:
            physics = rollout.world_physics(str(world.manifest))
            m = physics.world_map()
            # Over every intersection (and the training start), not only the drawn test
            # starts: the world's limit does not change with the number of starts.
            limits = [time_limit.auto_limit(domain, m, rollout.start_xy(s, str(world.manifest)))
                      for s in (start,) + tuple(world.intersections)]
            worst = max(limits, key=lambda lim: lim.seconds)
            limit = worst.seconds
            text = "auto, the largest over its intersections: " + worst.text().removeprefix(
                "time limit auto: ")
        else:
            limit, text = float(w.time_limit), "given"
        tasks = tuple(domain.tasks)
        for i, c in enumerate(spec.claims):
            specs = [ClaimSpec(id=part_id(c.id, j), claim=c.claim, **part.model_dump(
                exclude_defaults=True)) for j, part in enumerate(c.all)]
            try:
                claims_module.validate(specs, base_exp.agents, base_exp.learner, tasks, False,
                                       f"{spec.path}")
            except ValueError as e:
                raise ScenarioError(str(e).replace("claims[", f"claims[{i}].all[", 1)
                                    + f" (world {key})") from None
        mean = round(float(np.mean(file_domain.initial_intentions)), 10)
        sets = tuple((name, tuple(tasks[i] for i in members)) for name, members
                     in zip(domain.redundancy_set_names, domain.redundancy_sets))
        plans.append(WorldPlan(key=key, manifest=str(world.manifest), domain_path=str(dpath),
                               train_start=start, test_starts=tests, time_limit=limit,
                               time_limit_text=text,
                               generate=None if w.generate is None else w.generate.model_dump(),
                               tasks=tasks, sets=sets, mean=mean))
    return plans
