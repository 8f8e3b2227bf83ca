"""Sweep files: their schema and loading, parameters by name, the grid's points and cells,
and the hash of everything that determines a point (`point_hash`, for resume).

A sweep file (TOML, documented in experiments/README.md) names experiments and, per
parameter (a dotted name in the domain file's layout, e.g. `initial.intentions.GetPensFromSC`,
`learning.gamma`, `coefficients.intention_self`, or an experiment field `training.max_runs`,
`testing.time_limit`), a list of values or a range of factors of the parameter's value.
A point of the grid runs every experiment once (a `Cell`: the experiment's file, the
point's overrides and fields); `build_experiment` makes a cell's experiment.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Any, Callable, Mapping

from hdca_mj.agent.domain import DomainError, default_domain_path, load_domain, read_toml
from hdca_mj.harness import claims, experiments, fingerprint
from hdca_mj.util.resources import data_dir
from hdca_mj.util.toml import deep_merge, unwrap_value

# Experiment fields a sweep may set (name -> Experiment attribute).
EXPERIMENT_FIELDS = {
    "training.max_runs": "max_training_runs",
    "testing.time_limit": "time_limit",
}


class SweepError(DomainError):
    """A sweep file that cannot be used; the one-line message names the file and field."""


# ------------------------------------------------------------------------- sweep files
def _load_models():
    from pydantic import BaseModel, ConfigDict, Field

    from hdca_mj.util.schema import FiniteNumber

    class Relative(BaseModel):
        """A range of factors of the parameter's value: `steps` values from `from` to `to`."""
        model_config = ConfigDict(extra="forbid", populate_by_name=True)
        start: float = Field(alias="from")
        stop: float = Field(alias="to")
        steps: int = Field(ge=2)

    class Parameter(BaseModel):
        model_config = ConfigDict(extra="forbid")
        values: list[FiniteNumber] | None = Field(default=None, min_length=1)
        relative: Relative | None = None

    class Sweep(BaseModel):
        model_config = ConfigDict(extra="forbid")
        description: str = ""
        experiments: list[str] = Field(min_length=1)

    class SweepFile(BaseModel):
        model_config = ConfigDict(extra="forbid")
        sweep: Sweep
        parameters: dict[str, Parameter] = Field(min_length=1)

    return SweepFile


@dataclasses.dataclass
class Cell:
    """One experiment at one point: its file, this point's overrides and values."""

    experiment: str                 # the experiment file's path
    name: str                       # the experiment's name
    overrides: dict                 # domain overrides of the point (merged over the file's)
    fields: dict                    # experiment fields of the point (EXPERIMENT_FIELDS)
    values: dict                    # parameter -> absolute value at this point
    extra_starts: bool = True       # False drops the experiment's extra (unthresholded) starts
    seeds: tuple | None = None      # the test seeds (headings), instead of the file's


@dataclasses.dataclass
class Point:
    index: int
    label: str
    values: dict                    # parameter -> value (as the sweep names it)
    cells: list[Cell]
    meta: dict = dataclasses.field(default_factory=dict)

    @property
    def file_name(self) -> str:
        return f"{self.index:04d}.json"


@dataclasses.dataclass
class SweepSpec:
    path: Path
    description: str
    experiments: list[str]          # experiment file paths
    parameters: dict[str, list]     # dotted name -> values, in file order
    points: list[Point]


def sweep_path(name_or_path: str | Path) -> Path:
    """A sweep file: a path, or the name of one in experiments/sweeps/."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.is_file():
        return p
    return data_dir("experiments") / "sweeps" / f"{name_or_path}.toml"


def load_sweep(name_or_path: str | Path, max_runs: int | None = None,
               say: Callable[[str], None] | None = None) -> SweepSpec:
    """Loads a sweep file and validates it wholly (every grid point's domain too), before
    anything runs; a bad file is one SweepError line naming the file and the field. The
    grid's size (points, runs, an estimate of CPU time) is computed from its axes before any
    point is built, said through `say`, and a grid of more runs than `max_runs` (None:
    `limits.DEFAULT_MAX_RUNS`) is refused."""
    path = sweep_path(name_or_path)
    if not path.exists():
        raise SweepError(f"sweep {str(name_or_path)!r}: no such file; valid choices are a path "
                         f"to a .toml file or {', '.join(available_sweeps()) or '(none)'}")
    raw = read_toml(path, "sweep file")
    try:
        from pydantic import ValidationError
    except ImportError:  # pragma: no cover - the sweep extra is not installed
        raise SweepError(MISSING_EXTRA) from None
    model = _load_models()
    try:
        spec = model.model_validate(raw)
    except ValidationError as e:
        from hdca_mj.util.schema import one_line
        raise SweepError(one_line(e, model, str(path))) from None
    exp_paths, loaded = [], []
    for i, name in enumerate(spec.sweep.experiments):
        p = Path(name)
        if p.suffix == ".toml" and not p.is_absolute():
            p = path.parent / p
        elif p.suffix != ".toml":
            p = experiments.experiment_path(name)
        if not p.exists():
            raise SweepError(f"{path}: sweep.experiments[{i}]: {name!r}: valid choices are "
                             f"{', '.join(experiments.available_experiments())} or a path to a "
                             ".toml file (relative to the sweep file)")
        try:
            loaded.append(experiments.load_experiment(p))
        except DomainError as e:
            raise SweepError(f"{path}: sweep.experiments[{i}]: {e}") from None
        exp_paths.append(str(p.resolve()))
    _check_size(path, spec.parameters, loaded, max_runs, say)
    grid: dict[str, list] = {}
    for name, prm in spec.parameters.items():
        field = f'parameters."{name}"'
        if (prm.values is None) == (prm.relative is None):
            raise SweepError(f"{path}: {field}: give exactly one of values, relative")
        bases = [base_value(p, name, f"{path}: {field}") for p in exp_paths]
        if prm.values is not None:
            vals = list(prm.values)
        else:
            if len(set(bases)) > 1:
                raise SweepError(f"{path}: {field}.relative: the experiments give {name} "
                                 f"different values ({bases}); use values")
            r = prm.relative
            vals = [bases[0] * (r.start + (r.stop - r.start) * k / (r.steps - 1))
                    for k in range(r.steps)]
        if isinstance(bases[0], int):
            if any(v != int(v) for v in vals):
                raise SweepError(f"{path}: {field}: {name} is a whole number; got {vals}")
            vals = [int(v) for v in vals]
        else:
            vals = [float(v) for v in vals]
        grid[name] = vals
    points = []
    for index, combo in enumerate(itertools.product(*grid.values())):
        values = dict(zip(grid, combo))
        label = ", ".join(f"{short_name(k)}={fmt_value(v)}" for k, v in values.items())
        cells = []
        for p in exp_paths:
            cell = make_cell(p, values)
            try:
                build_experiment(cell, overrides_source=f"{path} parameters ({label})")
            except DomainError as e:
                raise SweepError(str(e)) from None
            cells.append(cell)
        points.append(Point(index, label, values, cells))
    return SweepSpec(path, spec.sweep.description, exp_paths, grid, points)


def _check_size(path: Path, parameters: Mapping, exps: list, max_runs: int | None,
                say: Callable[[str], None] | None) -> None:
    """The grid's size from its axes alone (a list's length, a range's steps): points x the
    runs of every experiment at a point (its test runs, and its training runs at most),
    said and checked against the run limit before any point is built."""
    from hdca_mj.util import limits
    sizes = [len(p.values) if p.values is not None else
             p.relative.steps if p.relative is not None else 1 for p in parameters.values()]
    points = math.prod(sizes)
    per_point = sum(len(e.agents) * (len(e.test_starts) * len(e.seeds)
                                     + len(e.extra_starts) * len(e.extra_seeds))
                    + (e.max_training_runs if e.method != "hebbian" else 1) for e in exps)
    runs = points * per_point
    what = (f"sweep {path}: {points:,} points ({' x '.join(map(str, sizes))}) x "
            f"{len(exps)} experiment{'s' if len(exps) != 1 else ''}")
    try:
        line = limits.announce(what, runs, runs * limits.ERRAND_RUN_S, max_runs)
    except limits.LimitError as e:
        raise SweepError(str(e)) from None
    if say is not None:
        say(f"{line} (training runs counted at their max_runs); validating every point")


def available_sweeps() -> list[str]:
    return sorted(p.stem for p in (data_dir("experiments") / "sweeps").glob("*.toml"))


def name_parts(name: str) -> list[str]:
    """A dotted parameter name's keys in the domain file's layout. Eq. 1's links are
    `links.ROW.SOURCE` with element names that hold a dot themselves (`I.Task`, `D.desire`):
    links.D.getPens.I.GetPensFromSC is ["links", "D.getPens", "I.GetPensFromSC"]."""
    parts = name.split(".")
    if parts[0] == "links" and len(parts) == 5:
        return ["links", ".".join(parts[1:3]), ".".join(parts[3:5])]
    return parts


def short_name(name: str) -> str:
    return name_parts(name)[-1]


def fmt_value(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


MISSING_EXTRA = ("sweeps need the 'sweep' extra (Ray, pydantic, tqdm): "
                  "pip install 'hdca-mujoco[sweep]' (or make install-dev)")


# ----------------------------------------------------------------- parameters by name
def domain_raw() -> dict:
    return read_toml(default_domain_path(), "domain file")


def parameter_table(raw: Mapping, name: str) -> Mapping | None:
    """The {value, unit, why} table of a dotted name in a domain file's layout, or None."""
    node: Any = raw
    for part in name_parts(name):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node if isinstance(node, Mapping) and "value" in node else None


def domain_parameter_names(raw: Mapping | None = None) -> list[str]:
    """Every {value, unit, why} parameter of the domain file, as dotted names, in file order."""
    raw = domain_raw() if raw is None else raw
    out = []

    def walk(node, prefix):
        for k, v in node.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, Mapping):
                if "value" in v and "unit" in v:
                    out.append(name)
                else:
                    walk(v, name)
    walk(raw, "")
    return out


def resolve_name(name: str, where: str) -> str:
    """The full dotted name of a sweep parameter (a bare coefficient name gets its
    `coefficients.` prefix); an unknown name is a SweepError listing the valid ones."""
    if name in EXPERIMENT_FIELDS:
        return name
    raw = domain_raw()
    if parameter_table(raw, name) is not None:
        return name
    if parameter_table(raw, f"coefficients.{name}") is not None:
        return f"coefficients.{name}"
    valid = domain_parameter_names(raw) + list(EXPERIMENT_FIELDS)
    raise SweepError(f"{where}: unknown parameter; valid choices are {', '.join(valid)}")


def base_value(experiment_path: str, name: str, where: str = "parameter"):
    """A parameter's value in an experiment: the experiment's override, else the domain's."""
    name = resolve_name(name, where)
    if name in EXPERIMENT_FIELDS:
        exp = experiments.load_experiment(experiment_path)
        return getattr(exp, EXPERIMENT_FIELDS[name])
    exp_raw = read_toml(experiment_path, "experiment file").get("domain", {})
    node: Any = exp_raw
    for part in name_parts(name):
        node = node.get(part) if isinstance(node, Mapping) else None
    if isinstance(node, Mapping):
        node = node.get("value")
    if node is None:
        node = parameter_table(domain_raw(), name)["value"]
    return node


def make_cell(experiment_path: str, values: Mapping[str, Any]) -> Cell:
    """An experiment at the point `values` (parameter name -> absolute value)."""
    overrides: dict = {}
    fields = {}
    full = {}
    for name, v in values.items():
        name = resolve_name(name, f"parameter {name}")
        full[name] = v
        if name in EXPERIMENT_FIELDS:
            fields[name] = v
            continue
        node = overrides
        parts = name_parts(name)
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = {"value": v}
    return Cell(experiment_path, Path(experiment_path).stem, overrides, fields, full)


def build_experiment(cell: Cell, overrides_source: str = "sweep point"):
    """The experiment of a cell: its file, with the point's overrides and fields applied."""
    exp = experiments.load_experiment(cell.experiment)
    merged = deep_merge(exp.domain_overrides, cell.overrides, on_leaf=unwrap_value)
    domain = load_domain(exp.domain_path, overrides=merged, overrides_source=overrides_source)
    changes = {"domain_overrides": merged, "domain": domain}
    for name, v in cell.fields.items():
        attr = EXPERIMENT_FIELDS[name]
        if attr == "max_training_runs" and (not isinstance(v, int) or v < 1):
            raise SweepError(f"{overrides_source}: {name}: {v!r}: a whole number >= 1")
        if attr == "time_limit" and not v > 0:
            raise SweepError(f"{overrides_source}: {name}: {v!r}: a number of seconds > 0")
        changes[attr] = float(v) if attr == "time_limit" else v
    if not cell.extra_starts:          # and the claims on them, as for a file without them
        changes["extra_starts"] = ()
        changes["claims"] = tuple(claims.with_default(list(exp.claims), has_extra=False))
    if cell.seeds is not None:
        changes["seeds"] = tuple(cell.seeds)
    return dataclasses.replace(exp, **changes)




def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@functools.lru_cache(maxsize=None)
def _experiment_world(path: str, sha: str) -> str | None:
    """The world an experiment file names (its manifest; None: the office), by file content."""
    return experiments.load_experiment(path).world


def point_hash(point: Point) -> str:
    """Everything that determines a point's results: domain file, experiment files, the
    point's overrides and fields, the world of each experiment (`fingerprint.world_version`)
    and the world events' values, code version (`fingerprint.code_version`: the package
    version and the source of every module a run executes)."""
    from hdca_mj.suite import events as world_events
    cells, worlds = [], []
    for c in point.cells:
        sha = _sha(Path(c.experiment).read_bytes())
        cells.append({"experiment": sha, "name": c.name, "overrides": c.overrides,
                      "fields": c.fields, "extra_starts": c.extra_starts,
                      **({"seeds": list(c.seeds)} if c.seeds is not None else {})})
        worlds.append(fingerprint.world_version(_experiment_world(c.experiment, sha)))
    doc = {"domain": _sha(default_domain_path().read_bytes()), "cells": cells,
           "world": worlds, "events": world_events.parameters(),
           "version": fingerprint.code_version()}
    return _sha(json.dumps(doc, sort_keys=True).encode())
