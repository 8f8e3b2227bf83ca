"""Parameter sweeps on Ray: every point of a grid of parameter values runs experiments.

A sweep file (TOML, documented in experiments/README.md) names experiments and, per
parameter (a dotted name in the domain file's layout, e.g. `initial.intentions.GetPensFromSC`,
`learning.gamma`, `coefficients.intention_self`, or an experiment field `training.max_runs`,
`testing.time_limit`), a list of values or a range of factors of the parameter's value.

The unit of work is one run: an experiment at a point is one training task (its runs depend
on each other, so they run in sequence) and then one task per test run. Every task builds its
world and agent from plain data (file paths, override tables, learned coefficients as lists);
nothing live crosses a process boundary. The engine is Ray (`RayEngine`): a local instance, or
a cluster given by its address; `SerialEngine` runs the same tasks in this process. Both give
the same results, bit for bit: every run is deterministic and independent of the schedule.

Only the main process writes: each point's file (OUT/points/NNNN.json: claims, summaries,
figures and every run record) as soon as the point is complete, then OUT/sweep.json,
OUT/sweep.md and a plot per parameter. A point's file carries the hash of everything that
determines it (domain file, experiment file, overrides, world files, code version);
`resume` skips points whose file has the same hash and reruns the others.
"""
from __future__ import annotations

import collections
import dataclasses
import hashlib
import itertools
import json
import logging
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import hdca_mj  # noqa: F401  (MUJOCO_GL before mujoco)
from hdca_mj.harness import experiments
from hdca_mj.harness import fingerprint
from hdca_mj.agent.domain import DomainError, default_domain_path, load_domain, read_toml
from hdca_mj.util.atomic import write_json_atomic, write_text_atomic
from hdca_mj.util.resources import data_dir

# Experiment fields a sweep may set (name -> (Experiment attribute, type check)).
EXPERIMENT_FIELDS = {
    "training.max_runs": "max_training_runs",
    "testing.time_limit": "time_limit",
}
MAX_RETRIES = 3  # a task whose worker dies is run again, up to this many times


class SweepError(DomainError):
    """A sweep file that cannot be used; the one-line message names the file and field."""


# ------------------------------------------------------------------------- sweep files
def _load_models():
    from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt

    class Relative(BaseModel):
        """A range of factors of the parameter's value: `steps` values from `from` to `to`."""
        model_config = ConfigDict(extra="forbid", populate_by_name=True)
        start: float = Field(alias="from")
        stop: float = Field(alias="to")
        steps: int = Field(ge=2)

    class Parameter(BaseModel):
        model_config = ConfigDict(extra="forbid")
        values: list[StrictInt | StrictFloat] | None = Field(default=None, min_length=1)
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


def _valid_keys(model, loc: tuple) -> list[str]:
    """The field names valid at `loc` (the location of an unknown key) of a pydantic model."""
    import types
    import typing
    from pydantic import BaseModel
    tp: Any = model
    for part in loc[:-1]:
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            field = tp.model_fields.get(part) or next(
                (f for f in tp.model_fields.values() if f.alias == part), None)
            if field is None:
                return []
            tp = field.annotation
        elif typing.get_origin(tp) is dict:
            tp = typing.get_args(tp)[1]
        while typing.get_origin(tp) in (typing.Union, types.UnionType):  # X | None
            tp = next(a for a in typing.get_args(tp) if a is not type(None))
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [f.alias or n for n, f in tp.model_fields.items()]
    return []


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
    if p.suffix == ".toml" or p.exists():
        return p
    return data_dir("experiments") / "sweeps" / f"{name_or_path}.toml"


def load_sweep(name_or_path: str | Path) -> SweepSpec:
    """Loads a sweep file and validates it wholly (every grid point's domain too), before
    anything runs; a bad file is one SweepError line naming the file and the field."""
    path = sweep_path(name_or_path)
    if not path.exists():
        raise SweepError(f"sweep {str(name_or_path)!r}: no such file; valid choices are a path "
                         f"to a .toml file or {', '.join(available_sweeps()) or '(none)'}")
    raw = read_toml(path, "sweep file")
    try:
        from pydantic import ValidationError
    except ImportError:  # pragma: no cover - the sweep extra is not installed
        raise SweepError(_MISSING_EXTRA) from None
    model = _load_models()
    try:
        spec = model.model_validate(raw)
    except ValidationError as e:
        err = e.errors()[0]
        loc = tuple(p for p in err["loc"] if p not in ("int", "float"))  # union members
        if err["type"].startswith(("int_", "float_")):
            err = {**err, "msg": "must be a number"}
        field = ".".join(f'"{p}"' if isinstance(p, str) and "." in p else str(p) for p in loc)
        if err["type"] == "extra_forbidden":
            valid = _valid_keys(model, loc)
            raise SweepError(f"{path}: {field}: unknown field; valid choices are "
                             f"{', '.join(valid)}") from None
        if err["type"] == "missing":
            raise SweepError(f"{path}: {field}: missing") from None
        raise SweepError(f"{path}: {field}: {err['msg']} (got {err.get('input')!r})") from None
    exp_paths = []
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
            experiments.load_experiment(p)
        except DomainError as e:
            raise SweepError(f"{path}: sweep.experiments[{i}]: {e}") from None
        exp_paths.append(str(p.resolve()))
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
        label = ", ".join(f"{short_name(k)}={_fmt(v)}" for k, v in values.items())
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


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


_MISSING_EXTRA = ("sweeps need the 'sweep' extra (Ray, pydantic, tqdm): "
                  "pip install 'hdca-mujoco[sweep]' (or make install-dev)")


# ----------------------------------------------------------------- parameters by name
def _domain_raw() -> dict:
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
    raw = _domain_raw() if raw is None else raw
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
    raw = _domain_raw()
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
        node = parameter_table(_domain_raw(), name)["value"]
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


def merge_overrides(base: Mapping, over: Mapping) -> dict:
    """`over` merged into `base` (both in the domain file's layout); {"value": x} replaces
    the value of a {value, unit, why} table, or a bare number."""
    out = dict(base)
    for k, v in over.items():
        old = out.get(k)
        if isinstance(v, Mapping) and isinstance(old, Mapping):
            out[k] = merge_overrides(old, v)
        elif isinstance(v, Mapping) and set(v) == {"value"} and old is not None:
            out[k] = v["value"]
        else:
            out[k] = v
    return out


def build_experiment(cell: Cell, overrides_source: str = "sweep point"):
    """The experiment of a cell: its file, with the point's overrides and fields applied."""
    exp = experiments.load_experiment(cell.experiment)
    merged = merge_overrides(exp.domain_overrides, cell.overrides)
    domain = load_domain(exp.domain_path, overrides=merged, overrides_source=overrides_source)
    changes = {"domain_overrides": merged, "domain": domain}
    for name, v in cell.fields.items():
        attr = EXPERIMENT_FIELDS[name]
        if attr == "max_training_runs" and (not isinstance(v, int) or v < 1):
            raise SweepError(f"{overrides_source}: {name}: {v!r}: a whole number >= 1")
        if attr == "time_limit" and not v > 0:
            raise SweepError(f"{overrides_source}: {name}: {v!r}: a number of seconds > 0")
        changes[attr] = float(v) if attr == "time_limit" else v
    if not cell.extra_starts:
        changes["extra_starts"] = ()
    if cell.seeds is not None:
        changes["seeds"] = tuple(cell.seeds)
    return dataclasses.replace(exp, **changes)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def world_hash() -> str:
    """A hash of every file of the world (the MJCF office and its assets)."""
    h = hashlib.sha256()
    for p in sorted(data_dir("assets").rglob("*")):
        if p.is_file():
            h.update(p.relative_to(data_dir("assets")).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def point_hash(point: Point, world: str | None = None) -> str:
    """Everything that determines a point's results: domain file, experiment files, the
    point's overrides and fields, world files, code version (`fingerprint.code_version`: the
    package version and the source of every module a run executes)."""
    cells = [{"experiment": _sha(Path(c.experiment).read_bytes()), "name": c.name,
              "overrides": c.overrides, "fields": c.fields,
              "extra_starts": c.extra_starts,
              **({"seeds": list(c.seeds)} if c.seeds is not None else {})}
             for c in point.cells]
    doc = {"domain": _sha(default_domain_path().read_bytes()), "cells": cells,
           "world": world or world_hash(), "version": fingerprint.code_version()}
    return _sha(json.dumps(doc, sort_keys=True).encode())


# ------------------------------------------------------------------------------ tasks
# The task functions: module-level, plain data in and out (Ray imports them by name).
def sweep_training(cell: Cell) -> dict:
    """An experiment's training at a point: the learned-coefficients dict (with its log)."""
    return experiments.train(build_experiment(cell))


def sweep_test_run(job: tuple) -> tuple[str, dict]:
    """One test run: (run key, run record); no trace or path (sweeps draw no pictures)."""
    job = job[:7] + (False,) + job[8:]          # with_trace (index 7): off
    key, record, _ = experiments._test_job(job)
    return key, record


# ---------------------------------------------------------------------------- engines
class SerialEngine:
    """Runs the tasks in this process, one at a time, in submission order."""

    name = "serial"
    capacity = 1

    def __init__(self):
        self._queue: collections.OrderedDict = collections.OrderedDict()
        self._n = 0

    def submit(self, fn: Callable, arg) -> int:
        self._n += 1
        self._queue[self._n] = (fn, arg)
        return self._n

    def wait(self, handles: list) -> list[tuple[Any, Any]]:
        h = handles[0]
        fn, arg = self._queue.pop(h)
        return [(h, fn(arg))]

    def close(self) -> None:
        pass


class RayEngine:
    """Runs the tasks on Ray: a cluster at `address` (or RAY_ADDRESS), else a local instance
    with `workers` CPUs that starts here and stops on `close`. A task whose worker dies is
    retried (MAX_RETRIES); an exception raised by a task is not (it would raise again)."""

    name = "ray"

    def __init__(self, workers: int = 2, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise SweepError(_MISSING_EXTRA) from None
        self.ray = ray
        address = address or os.environ.get("RAY_ADDRESS") or None
        env = {"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}}
        kwargs = dict(include_dashboard=False, log_to_driver=False,
                      logging_level=logging.WARNING, runtime_env=env)
        t0 = time.perf_counter()
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=workers, **kwargs)
        self.start_s = time.perf_counter() - t0
        self.address = address
        self.cpus = int(ray.cluster_resources().get("CPU", workers))
        self.capacity = max(2, 2 * self.cpus)
        self._remote = {}

    def submit(self, fn: Callable, arg):
        if fn not in self._remote:
            self._remote[fn] = self.ray.remote(max_retries=MAX_RETRIES, num_cpus=1)(fn)
        return self._remote[fn].remote(arg)

    def wait(self, handles: list) -> list[tuple[Any, Any]]:
        self.ray.wait(handles, num_returns=1)  # blocks until one is done
        ready, _ = self.ray.wait(handles, num_returns=len(handles), timeout=0)
        return [(h, self.ray.get(h)) for h in ready]

    def close(self) -> None:
        self.ray.shutdown()


# ---------------------------------------------------------------------------- progress
class Progress:
    """Runs done, runs per second, time left: a tqdm bar on a terminal, plain lines else."""

    def __init__(self, total: int, say: Callable[[str], None], tty: bool | None = None):
        self.say = say
        self.total = total
        self.done = 0
        self.t0 = time.perf_counter()
        self.last = 0.0
        tty = sys.stderr.isatty() if tty is None else tty
        self.bar = None
        if tty:
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit="run", desc="sweep", dynamic_ncols=True)

    def add_total(self, n: int) -> None:
        self.total += n
        if self.bar is not None:
            self.bar.total = self.total
            self.bar.refresh()

    def update(self, n: int = 1) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)

    def line(self) -> str:
        dt = time.perf_counter() - self.t0
        rate = self.done / dt if dt > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        return (f"{self.done}/{self.total} runs, {rate:.2f} runs/s, "
                f"{'?' if math.isnan(left) else f'{left:.0f}'} s left")

    def note(self, msg: str) -> None:
        if self.bar is not None:
            self.bar.write(msg)
        else:
            self.say(f"{msg} [{self.line()}]")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# ------------------------------------------------------------------------------ runner
def _n_tests(exp) -> int:
    return len(exp.agents) * (len(exp.test_starts) * len(exp.seeds)
                              + len(exp.extra_starts) * len(exp.extra_seeds))


def point_summary(point: Point, results: dict[str, dict]) -> dict:
    """A point's entry of sweep.json: its values, and per experiment claims and figures."""
    out = {"index": point.index, "label": point.label, "values": point.values, **point.meta,
           "experiments": {}}
    for name, r in results.items():
        if "error" in r:
            out["experiments"][name] = {"error": r["error"]}
            continue
        out["experiments"][name] = {
            "values": r.get("values", {}),
            "training": {k: v for k, v in r["training"].items() if k != "runs"},
            "summary": r["summary"],
            "claims": [{k: c[k] for k in ("id", "claim", "ours", "holds")} for c in r["claims"]],
            "figures": r["figures"],
        }
    return out


def run_points(points: list[Point], out_dir: str | Path, engine, resume: bool = False,
               say: Callable[[str], None] = print, tty: bool | None = None,
               on_point: Callable[[Point, dict], None] | None = None) -> list[dict]:
    """Runs every point's experiments on `engine`; writes OUT/points/NNNN.json per point as
    it completes (only here, in the main process). Returns the points' summaries in order.

    Scheduling: test runs of trained cells go first, trainings fill the rest, with at most
    `engine.capacity` tasks in flight, so points complete one after another."""
    out_dir = Path(out_dir)
    pdir = out_dir / "points"
    pdir.mkdir(parents=True, exist_ok=True)
    world = world_hash()
    summaries: dict[int, dict] = {}
    todo: list[tuple[Point, str]] = []
    for p in points:
        h = point_hash(p, world)
        f = pdir / p.file_name
        if resume and f.exists():
            try:
                old = json.loads(f.read_text())
            except (OSError, ValueError):
                old = {}
            if old.get("hash") == h:
                summaries[p.index] = point_summary(p, old["experiments"])
                continue
            say(f"point {p.index} ({p.label}): configuration changed, rerun")
        todo.append((p, h))
    if resume:
        say(f"{len(points) - len(todo)} of {len(points)} points resumed, {len(todo)} to run")

    # Per cell: the experiment, its learned coefficients, its test records.
    state = {}
    total = 0
    for p, _ in todo:
        for k, c in enumerate(p.cells):
            exp = build_experiment(c)
            state[(p.index, k)] = {"exp": exp, "records": {}, "learned": None,
                                   "n_tests": _n_tests(exp)}
            total += 1 + _n_tests(exp)  # training counts as one run until its size is known
    progress = Progress(total, say, tty)
    remaining = {p.index: len(p.cells) for p, _ in todo}
    results: dict[int, dict] = {p.index: {} for p, _ in todo}
    by_index = {p.index: (p, h) for p, h in todo}
    trainings = collections.deque((p.index, k) for p, _ in todo for k in range(len(p.cells)))
    tests: collections.deque = collections.deque()
    inflight: dict[Any, tuple] = {}

    def finish_cell(pi, k, result):
        results[pi][state[(pi, k)]["exp"].name] = result
        remaining[pi] -= 1
        if remaining[pi]:
            return
        p, h = by_index[pi]
        doc = {"index": pi, "label": p.label, "values": p.values, "hash": h, **p.meta,
               "experiments": results[pi]}
        write_json_atomic(pdir / p.file_name, doc)
        summaries[pi] = point_summary(p, results[pi])
        progress.note(f"point {pi} ({p.label}): " + _brief(summaries[pi]))
        if on_point:
            on_point(p, summaries[pi])

    def cell_result(pi, k):
        s = state[(pi, k)]
        from hdca_mj.harness import claims
        r = experiments.experiment_result(s["exp"], s["learned"], s["records"])
        r["figures"] = claims.figures(r)
        r["values"] = by_index[pi][0].cells[k].values
        return r

    try:
        while trainings or tests or inflight:
            while len(inflight) < engine.capacity and (tests or trainings):
                if tests:
                    pi, k, job = tests.popleft()
                    inflight[engine.submit(sweep_test_run, job)] = ("test", pi, k)
                else:
                    pi, k = trainings.popleft()
                    cell = by_index[pi][0].cells[k]
                    inflight[engine.submit(sweep_training, cell)] = ("train", pi, k)
            for handle, value in _wait(engine, list(inflight), state, inflight):
                kind, pi, k = inflight.pop(handle)
                s = state[(pi, k)]
                if isinstance(value, _Failed):
                    progress.note(f"point {pi}: {s['exp'].name}: {kind} failed: {value.message}")
                    # The whole cell fails; drop its queued and running tests.
                    for t in [t for t in tests if t[:2] == (pi, k)]:
                        tests.remove(t)
                    for h2 in [h2 for h2, v in inflight.items() if v[1:] == (pi, k)]:
                        inflight.pop(h2)
                    if not s.get("failed"):
                        s["failed"] = True
                        finish_cell(pi, k, {"error": f"{kind}: {value.message}"})
                    continue
                if s.get("failed"):
                    continue
                if kind == "train":
                    s["learned"] = value
                    n = max(1, value["training"].get("n_runs", 1))
                    progress.add_total(n - 1)
                    progress.update(n)
                    jobs = experiments._test_jobs(s["exp"], value)
                    tests.extend((pi, k, j) for j in jobs)
                    if not jobs:
                        finish_cell(pi, k, cell_result(pi, k))
                else:
                    key, rec = value
                    s["records"][key] = rec
                    progress.update(1)
                    if len(s["records"]) == s["n_tests"]:
                        finish_cell(pi, k, cell_result(pi, k))
    finally:
        progress.close()
    return [summaries[p.index] for p in points]


class _Failed:
    def __init__(self, message: str):
        self.message = message


def _wait(engine, handles, state, inflight):
    """The finished tasks; a task that raised becomes a _Failed (its cell is reported as
    failed, the sweep goes on)."""
    try:
        return engine.wait(handles)
    except Exception as e:  # noqa: BLE001 - one task raised: find which
        if isinstance(engine, SerialEngine):
            return [(handles[0], _Failed(_one_line(e)))]
        ray = engine.ray
        out = []
        ready, _ = ray.wait(handles, num_returns=len(handles), timeout=0)
        for h in ready:
            try:
                out.append((h, ray.get(h)))
            except Exception as e2:  # noqa: BLE001
                out.append((h, _Failed(_one_line(e2))))
        return out


def _one_line(e: BaseException) -> str:
    cause = getattr(e, "cause", None) or e
    text = f"{type(cause).__name__}: {cause}".strip().splitlines()
    return text[-1] if text else type(cause).__name__


def _brief(summary: dict) -> str:
    parts = []
    for name, r in summary["experiments"].items():
        if "error" in r:
            parts.append(f"{name} ERROR {r['error']}")
            continue
        held = [c for c in r["claims"] if c["holds"] is not None]
        parts.append(f"{name} {sum(c['holds'] for c in held)}/{len(held)} claims hold")
    return "; ".join(parts)


# ------------------------------------------------------------------------- sweep outputs
def run_sweep(name_or_path: str | Path, out_dir: str | Path, workers: int = 2,
              address: str | None = None, resume: bool = False, serial: bool = False,
              say: Callable[[str], None] = print, tty: bool | None = None,
              engine=None) -> dict:
    """`hdca sweep`: validates the sweep file, runs its grid, writes sweep.json, sweep.md and
    one plot per parameter. `engine` (if given) is used and left open."""
    spec = load_sweep(name_or_path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    own = engine is None
    if own:
        engine = SerialEngine() if serial else RayEngine(workers, address)
    if engine.name == "ray":
        where, how = ((f"Ray cluster at {engine.address}", "connected") if engine.address
                      else ("local Ray instance", "started"))
        say(f"{where}: {engine.cpus} CPUs ({how} in {engine.start_s:.1f} s)")
    say(f"{spec.path}: {len(spec.points)} points x {len(spec.experiments)} experiments")
    t0 = time.perf_counter()
    done: dict[int, dict] = {}

    def write(p=None, s=None):
        if p is not None:
            done[p.index] = s
        doc = sweep_document(spec, [done[i] for i in sorted(done)])
        write_json_atomic(out_dir / "sweep.json", doc)
        write_text_atomic(out_dir / "sweep.md", sweep_markdown(doc))

    try:
        summaries = run_points(spec.points, out_dir, engine, resume, say, tty, write)
    finally:
        if own:
            engine.close()
    done = {s["index"]: s for s in summaries}
    write()
    doc = sweep_document(spec, summaries)
    doc["wall_s"] = round(time.perf_counter() - t0, 2)
    plots = sweep_plots(doc, out_dir)
    write_json_atomic(out_dir / "sweep.json", doc)
    write_text_atomic(out_dir / "sweep.md", sweep_markdown(doc))
    say(f"wrote {out_dir / 'sweep.json'}, {out_dir / 'sweep.md'}, "
        + ", ".join(str(out_dir / p) for p in plots))
    return doc


def sweep_document(spec: SweepSpec, summaries: list[dict]) -> dict:
    return {"sweep": str(spec.path), "description": spec.description,
            "experiments": [Path(p).stem for p in spec.experiments],
            "parameters": spec.parameters, "points": summaries}


def sweep_markdown(doc: dict) -> str:
    lines = [f"# Sweep {Path(doc['sweep']).name}", "", doc.get("description", ""), "",
             f"Experiments: {', '.join(doc['experiments'])}; parameters: "
             + ", ".join(f"`{k}` = {', '.join(_fmt(v) for v in vals)}"
                         for k, vals in doc["parameters"].items()), ""]
    for exp in doc["experiments"]:
        rows = [(p, p["experiments"].get(exp)) for p in doc["points"]]
        rows = [(p, r) for p, r in rows if r is not None]
        if not rows:
            continue
        first = next((r for _, r in rows if "error" not in r), None)
        lines += [f"## {exp}", ""]
        if first is None:
            lines += ["every point failed", ""]
            continue
        cols = [c["id"] for c in first["claims"]]
        lines.append("| point | " + " | ".join(cols) + " |")
        lines.append("|---" * (len(cols) + 1) + "|")
        for p, r in rows:
            if "error" in r:
                lines.append(f"| {p['label']} | error: {r['error']} |")
                continue
            cells = []
            for c in r["claims"]:
                mark = {True: "holds", False: "**fails**", None: ""}[c["holds"]]
                cells.append(f"{c['ours']}{' ' + mark if mark else ''}")
            lines.append(f"| {p['label']} | " + " | ".join(cells) + " |")
        lines.append("")
    if "wall_s" in doc:
        lines.append(f"Wall time {doc['wall_s']:.1f} s.")
    return "\n".join(lines) + "\n"


def _kind(doc: dict, exp: str, fid: str) -> str:
    for p in doc["points"]:
        for f in p["experiments"].get(exp, {}).get("figures", []):
            if f["id"] == fid:
                return f["kind"]
    return "count"


def sweep_plots(doc: dict, out_dir: Path) -> list[str]:
    """One PNG per parameter: every figure of every experiment against the value, the
    claim's threshold band shaded; other parameters (if any) as separate lines."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from hdca_mj.util.atomic import atomic_path
    written = []
    for param in doc["parameters"]:
        others = [q for q in doc["parameters"] if q != param]
        panels = []  # (experiment, figure id, label, lo, hi)
        for exp in doc["experiments"]:
            for p in doc["points"]:
                r = p["experiments"].get(exp, {})
                if "figures" in r:
                    for f in r["figures"]:
                        if (exp, f["id"]) not in [(a, b) for a, b, *_ in panels]:
                            panels.append((exp, f["id"], f["label"], f["lo"], f["hi"]))
                    break
        if not panels:
            continue
        ncol = min(3, len(panels))
        nrow = math.ceil(len(panels) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.0 * nrow), squeeze=False)
        for ax, (exp, fid, label, lo, hi) in zip(axes.flat, panels):
            series: dict[tuple, list] = {}
            for p in doc["points"]:
                r = p["experiments"].get(exp, {})
                f = next((f for f in r.get("figures", []) if f["id"] == fid), None)
                if f is None or f["value"] is None or not math.isfinite(f["value"]):
                    continue
                key = tuple((q, p["values"][q]) for q in others)
                claim = next((c for c in r["claims"] if c["id"] == f["claim"]), None)
                holds = claim["holds"] if claim else (f["value"] == f["lo"])
                series.setdefault(key, []).append((p["values"][param], f["value"], holds))
            for key, pts in series.items():
                pts.sort(key=lambda t: t[0])
                xs, ys = [a for a, _, _ in pts], [b for _, b, _ in pts]
                lab = ", ".join(f"{short_name(q)}={_fmt(v)}" for q, v in key) or None
                line, = ax.plot(xs, ys, "-", label=lab, lw=1.2)
                for x, y, h in pts:
                    ax.plot(x, y, "o" if h is not False else "X", ms=5 if h is not False else 7,
                            color=line.get_color() if h is not False else "tab:red")
            if _kind(doc, exp, fid) == "count":
                from matplotlib.ticker import MaxNLocator
                ys = [y for pts in series.values() for _, y, _ in pts]
                ys += [v for v in (lo, hi) if v is not None]
                if ys:
                    ax.set_ylim(min(ys) - 1, max(ys) + 1)
                ax.yaxis.set_major_locator(MaxNLocator(integer=True))
            if lo is not None:
                ax.axhspan(lo, hi if hi != lo else lo, color="tab:green", alpha=0.15)
                ax.axhline(lo, color="tab:green", lw=1, ls="--")
                if hi != lo:
                    ax.axhline(hi, color="tab:green", lw=1, ls="--")
            ax.set_title(f"{exp}: {label}", fontsize=9)
            ax.set_xlabel(param, fontsize=8)
            ax.tick_params(labelsize=8)
            ax.grid(alpha=0.3)
            if others and len(series) > 1:
                ax.legend(fontsize=6)
        for ax in list(axes.flat)[len(panels):]:
            ax.axis("off")
        fig.suptitle(f"{Path(doc['sweep']).name}: figures against {param} "
                     "(green band: the claim's threshold; red X: the claim fails)", fontsize=10)
        fig.tight_layout()
        name = f"{param}.png"
        with atomic_path(out_dir / name, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        written.append(name)
    return written
