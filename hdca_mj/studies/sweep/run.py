"""Running a sweep: its tasks on an engine, scheduled so that points complete one after
another, each point's file written as soon as it is complete.

The unit of work is one run: an experiment at a point is one training task (its runs depend
on each other, so they run in sequence) and then one task per test run. Every task builds its
world and agent from plain data (file paths, override tables, learned coefficients as lists);
nothing live crosses a process boundary. The engine (`hdca_mj.harness.jobs`) is Ray
(`RayEngine`: a local instance, or a cluster given by its address) or this process
(`InlineEngine`); every engine gives the same results, bit for bit: every run is
deterministic and independent of the schedule.

Only the main process writes: each point's file (OUT/points/NNNN.json: claims, summaries,
figures and every run record) as soon as the point is complete, then OUT/sweep.json,
OUT/sweep.md and a plot per parameter (`hdca_mj.studies.sweep.report`). A point's file
carries its `point_hash`; `resume` skips points whose file has the same hash and reruns the
others.
"""
from __future__ import annotations

import collections
import json
import time
from pathlib import Path
from typing import Any, Callable

import hdca_mj  # noqa: F401  (MUJOCO_GL before mujoco)
from hdca_mj.harness import experiments, provenance
from hdca_mj.harness.jobs import InlineEngine, RayEngine
from hdca_mj.studies.sweep.report import sweep_document, sweep_markdown, sweep_plots
from hdca_mj.studies.sweep.spec import Cell, Point, build_experiment, load_sweep, point_hash
from hdca_mj.util.atomic import write_json_atomic, write_text_atomic
from hdca_mj.util.progress import Progress


# ------------------------------------------------------------------------------ tasks
# The task functions: module-level, plain data in and out (Ray imports them by name).
def sweep_training(cell: Cell) -> dict:
    """An experiment's training at a point: the learned-coefficients dict (with its log)."""
    return experiments.train(build_experiment(cell))


def sweep_test_run(job: experiments.RunJob) -> tuple[str, dict]:
    """One test run: (run key, run record); no trace or path (sweeps draw no pictures)."""
    key, record, _ = experiments.run_job(job._replace(with_trace=False))
    return key, record


# progress: hdca_mj.util.progress (one class for every long command)


# ------------------------------------------------------------------------------ runner
def n_tests(exp) -> int:
    """An experiment's number of test runs."""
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
    summaries: dict[int, dict] = {}
    todo: list[tuple[Point, str]] = []
    for p in points:
        h = point_hash(p)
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
                                   "n_tests": n_tests(exp)}
            total += 1 + n_tests(exp)  # training counts as one run until its size is known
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
            for handle, outcome in engine.wait(list(inflight)):
                kind, pi, k = inflight.pop(handle)
                s = state[(pi, k)]
                if outcome.error is not None:
                    # A task that raised: its cell is reported as failed, the sweep goes on.
                    message = one_line(outcome.error)
                    progress.note(f"point {pi}: {s['exp'].name}: {kind} failed: {message}")
                    # The whole cell fails; drop its queued and running tests.
                    for t in [t for t in tests if t[:2] == (pi, k)]:
                        tests.remove(t)
                    for h2 in [h2 for h2, v in inflight.items() if v[1:] == (pi, k)]:
                        inflight.pop(h2)
                    if not s.get("failed"):
                        s["failed"] = True
                        finish_cell(pi, k, {"error": f"{kind}: {message}"})
                    continue
                value = outcome.value
                if s.get("failed"):
                    continue
                if kind == "train":
                    s["learned"] = value
                    n = max(1, value["training"].get("n_runs", 1))
                    progress.add_total(n - 1)
                    progress.update(n)
                    runs = experiments.run_jobs(s["exp"], value)
                    tests.extend((pi, k, j) for j in runs)
                    if not runs:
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


def one_line(e: BaseException) -> str:
    """A task's exception as one line (a Ray task's: the exception it raised)."""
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


def run_sweep(name_or_path: str | Path, out_dir: str | Path, workers: int = 2,
              address: str | None = None, resume: bool = False, serial: bool = False,
              say: Callable[[str], None] = print, tty: bool | None = None,
              engine=None, max_runs: int | None = None) -> dict:
    """`hdca sweep`: validates the sweep file, runs its grid, writes sweep.json, sweep.md and
    one plot per parameter. `engine` (if given) is used and left open. The grid's size is
    said, and checked against `max_runs` (`hdca_mj.util.limits`), before any point is
    built."""
    spec = load_sweep(name_or_path, max_runs=max_runs, say=say)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    own = engine is None
    if own:
        engine = InlineEngine() if serial else RayEngine(workers, address)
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
    doc["provenance"] = provenance.record(provenance.experiments_inputs(
        spec.experiments, **{"sweep file": spec.path}))
    plots = sweep_plots(doc, out_dir)
    write_json_atomic(out_dir / "sweep.json", doc)
    write_text_atomic(out_dir / "sweep.md", sweep_markdown(doc))
    say(f"wrote {out_dir / 'sweep.json'}, {out_dir / 'sweep.md'}, "
        + ", ".join(str(out_dir / p) for p in plots))
    return doc


