"""`hdca`: rollouts, training, experiments, reproduction, videos, benchmarks.

Bad input is a one-line error naming the field and the valid choices, with exit code 2; so
is an output that cannot be written (the message names the file). Every file a command
reads is validated before the first run. SIGINT and SIGTERM end a command with one line and
exit code 130 or 143, leaving no temporary file.

Exit codes: 0 when everything asked for holds; 1 when a run failed or timed out or a
thresholded claim does not hold (outputs written, the last line on stderr says what);
2 bad input; 130/143 signals.

Size: about 900 lines, over the package's 500, because it is the whole command line in
one place (the parser, one small `cmd_*` per command, the exit-code and signal handling):
each command's work lives in the harness, the studies and the outputs, and splitting the
glue would scatter the one surface a user reads.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

import hdca_mj  # noqa: F401  (sets MUJOCO_GL before anything imports mujoco)


class UsageError(Exception):
    """Input the user must change; printed as one line, exit code 2."""


class Terminated(BaseException):
    """SIGTERM, raised in the main process so that every `finally` and atomic write cleans
    up as for Ctrl-C."""


MAX_VIDEO_SIZE = 3840  # pixels (hdca_mj.outputs.video.MAX_SIZE)


def _suffix(path: str, suffix: str, option: str) -> Path:
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise UsageError(f"{option} {path!r}: the file name must end in {suffix}")
    return p


def _print_claim(c: dict) -> None:
    """One claim's line: its verdict, section, text, our figure and the paper's."""
    mark = {True: "holds", False: "DOES NOT HOLD", None: "reported"}[c["holds"]]
    _print(f"  [{mark}] {c['section']} {c['claim']}: ours {c['ours']} (paper {c['paper']})")


def _print(msg: str) -> None:
    print(msg, flush=True)


def _domain(args):
    from hdca_mj.agent.domain import load_domain
    from hdca_mj.harness.spec import domain_file
    return load_domain(domain_file(args.domain))


def _world(args):
    """--world as the resolved manifest path (None: the office); bad: a one-line error."""
    from hdca_mj.suite.world import load_world
    return str(load_world(getattr(args, "world", None)).manifest)


def _start(args, which: str = "default_start"):
    """--start, or the world's default (or showcase) start. `random` is drawn here, from
    --seed (a free hallway point, as the suite draws one), and returned as that point, so
    that the record holds the start that ran and the same seed gives the same start."""
    if args.start == "random":
        from hdca_mj import suite
        env = suite.load("courier", "errands", task_kwargs={
            "start": "random", "world": _world(args),
            "random": int(getattr(args, "seed", 0) or 0)})
        env.reset()
        x, y = env.task.start_point
        _print(f"random start from seed {getattr(args, 'seed', 0)}: ({x:.4f}, {y:.4f})")
        return (x, y)
    if args.start is not None:
        return args.start
    from hdca_mj.suite.world import load_world
    return getattr(load_world(args.world), which)


def _starts(args, agents, world):
    """The couriers' starts of video and view: --starts (one per agent, each checked), or
    --start (or the world's showcase start) for all, placed apart near it (said so)."""
    if not getattr(args, "starts", None):
        start = _start(args, "showcase_start")
        if len(agents) > 1:
            _print(f"{len(agents)} couriers from one start: placed apart near it (0.8 m "
                   "between centres along the hallway; --starts gives each its own)")
        return start
    if args.start is not None:
        raise UsageError("--starts and --start: give one of them")
    if len(args.starts) != len(agents):
        raise UsageError(f"--starts {' '.join(args.starts)}: {len(args.starts)} starts "
                         f"for {len(agents)} agents; valid: one per agent of --agents")
    from hdca_mj.rollout import check_start, start_value
    for value in args.starts:
        try:
            check_start(value, world)
        except ValueError as e:
            raise UsageError(f"--starts: {e}") from None
    return [start_value(v) for v in args.starts]


def _learned(args, domain):
    """--coefficients, validated (a file whose coefficients no longer match its content_hash
    is refused); one without a content_hash (written before files carried one, or by hand)
    is used as it is, with one line saying so."""
    from hdca_mj.agent.learning import load_learned
    if not args.coefficients:
        return None
    learned = load_learned(args.coefficients, domain)
    if learned.get("content_hash") is None:
        _print(f"note: {args.coefficients} has no content_hash (written before coefficients "
               "files carried one, or by hand): its coefficients are used unchecked")
    return learned


def _learned_per_agent(args, domain, kinds):
    """Per agent its learned coefficients: --coefficients, or trained first (one line).
    Coefficients given for kinds none of which learns would be ignored: a usage error."""
    learned = _learned(args, domain)        # the file validated first
    if getattr(args, "coefficients", None) and not any(domain.agent(k).learning for k in kinds):
        learners = ", ".join(n for n, a in domain.agents.items() if a.learning)
        raise UsageError(f"--coefficients {args.coefficients}: {', '.join(kinds)} "
                         f"{'does' if len(kinds) == 1 else 'do'} not learn, so the "
                         f"coefficients would be ignored; valid choices are a kind that "
                         f"learns ({learners})")
    from hdca_mj.harness.training import learned_per_agent
    return learned_per_agent(domain, kinds, learned, _print, getattr(args, "train", None))


def cmd_run(args) -> int:
    from hdca_mj import rollout, traces
    from hdca_mj.outputs import plots
    from hdca_mj.util.atomic import atomic_paths, json_text
    from hdca_mj.harness.testing import start_yaw
    domain = _domain(args)
    domain.agent(args.agent)
    world = _world(args)
    args.start = _start(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out!r}: is a file; valid choices are a new or an "
                         "existing folder")
    from hdca_mj.util.atomic import check_writable
    check_writable(out, folder=True)          # before the run, not after it
    video_path = _suffix(args.video, ".mp4", "--video") if args.video else None
    if video_path:
        from hdca_mj.outputs import video
        video.check_options(args.fps, args.width, args.height)
    _time_limit(args, domain, world)
    env = rollout.make_env(args.start, 1, args.time_limit, start_yaw(args.seed),
                           domain.param("cognition", "dt"), world=world)
    rollout.check_domain_world(domain, env.physics.world_map())
    learned = _learned_per_agent(args, domain, [args.agent])[0]
    paths = [out / "run.json", out / "trace.npz", out / "trace.png"]
    suffixes = [".tmp", ".npz", ".tmp.png"]
    if video_path:
        paths.append(video_path)
        suffixes.append(".tmp.mp4")
    # The outputs are written as a set: every file to a temporary beside it, all replaced
    # only once every one is complete.
    with atomic_paths(paths, suffixes) as tmps:
        if video_path:
            from hdca_mj.outputs import video
            results = video.record(domain, [args.agent], args.start, tmps[3], learned=learned,
                                   time_limit=args.time_limit, fps=args.fps, width=args.width,
                                   height=args.height, seed=args.seed, world=world)
            result = results[0]
        else:
            result, _ = rollout.run_errands(domain, args.agent, args.start, learned=learned,
                                            time_limit=args.time_limit, env=env)
        result.record["seed"] = args.seed
        from hdca_mj.harness import provenance
        from hdca_mj.harness.fingerprint import code_version, digest, world_version
        from hdca_mj.harness.training import learned_hash
        from hdca_mj.harness.spec import jsonable
        # What determines the record, as an experiment's run records have it (config_hash).
        result.record["config_hash"] = digest(
            "run", domain.fingerprint, world_version(world), code_version(), args.agent,
            jsonable(rollout.start_value(args.start)), args.seed, args.time_limit,
            learned_hash(learned) if learned is not None else None)
        inputs = {"domain": domain.path, "world": provenance.world_file(world)}
        if args.coefficients:
            inputs["coefficients"] = args.coefficients
        result.record["provenance"] = provenance.record(inputs)
        from hdca_mj.outputs.schemas import check_record
        check_record(result.record, str(paths[0]))    # what is written is the schema's
        traces.write_trace(tmps[1], result.trace)
        plots.activation_plot(result.trace, domain, result.record, tmps[2])
        tmps[0].write_text(json_text(result.record, paths[0]))
    r = result.record
    tasks = ", ".join(f"{t['name']} {t['time']:.1f}s" for t in r["tasks"])
    clearance = "n/a" if r["min_clearance_m"] is None else f"{r['min_clearance_m']:.3f} m"
    when = (f"in {r['completion_time_s']} s" if r["completion_time_s"] is not None
            else f"(time limit {args.time_limit:g} s)")
    _print(f"{r['agent']} from {r['start']}: {r['status']} {when}; "
           f"tasks {tasks or 'none'}; {rollout.redundancy_text(r)}; min clearance {clearance}"
           + (f"; {r['reason']}" if r.get("reason") else ""))
    _print("wrote " + ", ".join(map(str, paths)))
    if r["status"] != "completed":
        return _failed("run", f"the run did not complete ({r['status']}"
                       + (f": {r['reason']}" if r.get("reason") else "") + ")")
    return 0


def cmd_train(args) -> None:
    from hdca_mj.harness import experiments
    from hdca_mj.outputs import plots
    from hdca_mj.util.atomic import write_json_atomic
    out = _suffix(args.out, ".json", "--out")
    if out.is_dir():
        raise UsageError(f"--out {args.out!r}: is a folder; valid choices are a .json file")
    from hdca_mj.util.atomic import check_writable
    check_writable(out)                       # before the training, not after it
    exp = experiments.load_experiment(args.name, args.world, args.domain)
    from hdca_mj.harness import provenance
    learned = experiments.train(exp, _print)
    learned["provenance"] = provenance.record(provenance.experiment_inputs(exp))
    from hdca_mj.outputs import schemas
    schemas.check("coefficients", learned, str(out))
    write_json_atomic(out, learned)
    written = [out]
    if exp.method != "hebbian":
        png = out.with_suffix(".training.png")
        plots.learning_curve(learned["training"], png)
        written.append(png)
    _print(f"wrote {', '.join(map(str, written))}")


def _failed(command: str, what: str) -> int:
    """Exit code 1 with the one last line on stderr that says what failed (the outputs are
    written)."""
    print(f"hdca {command}: failed: {what}", file=sys.stderr)
    return 1


def _outcome(results: list[dict], what: str) -> int:
    """The exit code of commands that run experiments: 1 (and one last line saying what
    failed) if a test run did not complete or a thresholded claim does not hold, else 0."""
    failed_runs = [r for res in results for r in res.get("runs", []) + res.get("extra_runs", [])
                   if r["status"] != "completed"]
    failed_claims = [f"{res['experiment']}:{c['id']}" for res in results for c in res["claims"]
                     if c["holds"] is False]
    if not failed_runs and not failed_claims:
        return 0
    parts = []
    if failed_runs:
        statuses = sorted({r["status"] for r in failed_runs})
        parts.append(f"{len(failed_runs)} run(s) did not complete ({', '.join(statuses)})")
    if failed_claims:
        parts.append(f"{len(failed_claims)} claim(s) do not hold ({', '.join(failed_claims)})")
    return _failed(what, "; ".join(parts))


def _realization_options(sp) -> None:
    sp.add_argument("--realizations", type=_positive_int, default=None, metavar="N",
                    help="N realizations under seeded noise (training and tests repeated "
                         "in each), in OUT/realizations/rK/, and the robust summary "
                         "OUT/robust.json, OUT/robust.md; default: the one deterministic run")
    sp.add_argument("--noise", choices=("numerical", "default"), default=None,
                    help="the noise of the realizations (assets/noise.toml): numerical, a "
                         "start jitter of about 1 mm (the default), or default, the default "
                         "noise levels of sensors, pose, wheels and start")


def _realizations(args, names: list[str], what: str) -> int | None:
    """With --realizations: runs them, prints the robust claims and returns the exit code
    (1 if a thresholded claim does not hold robustly); None without it."""
    if args.realizations is None:
        if args.noise is not None:
            raise UsageError("--noise: only with --realizations N")
        return None
    from hdca_mj.harness import robust as robust_module
    out = Path(args.out)
    level = args.noise or "numerical"
    robust, _ = robust_module.run_realizations(
        names, out, args.realizations, level, workers=args.workers, resume=args.resume,
        progress=_print, world=args.world, domain_path=args.domain)
    failed = []
    for e in robust["experiments"]:
        for c in e["claims"]:
            if not c["thresholded"]:
                continue
            mark = "holds robustly" if c["robust"] else "NOT ROBUST"
            _print(f"  [{mark}] {e['experiment']} {c['id']}: holds in {c['holds_in']}/"
                   f"{c['of']} (95% CI {c['ci95'][0]:.2f}-{c['ci95'][1]:.2f})")
            if not c["robust"]:
                failed.append(f"{e['experiment']}:{c['id']}")
    _print(f"wrote {out / 'robust.json'}, {out / 'robust.md'} ({args.realizations} "
           f"realizations, noise {level}, in {out / 'realizations'})")
    if failed:
        return _failed(what, f"{len(failed)} claim(s) do not hold robustly "
                             f"({', '.join(failed)})")
    return 0


def cmd_experiment(args) -> int:
    from hdca_mj.harness import experiments
    code = _realizations(args, [args.name], "experiment")
    if code is not None:
        return code
    out = Path(args.out)
    # One result, or one per case of an experiment with cases (NAME.CASE).
    results = experiments.run_experiments([args.name], out, workers=args.workers,
                                          resume=args.resume, progress=_print,
                                          world=args.world, domain_path=args.domain)
    for result in results:
        if len(results) > 1:
            _print(f"{result['experiment']}:")
        for c in result["claims"]:
            _print_claim(c)
        _print(f"wrote {out / (result['experiment'] + '.json')}, "
               f"{out / (result['experiment'] + '.md')}")
    if any("case" in r for r in results):
        from hdca_mj.outputs import report
        from hdca_mj.util.atomic import write_text_atomic
        name = experiments.experiment_path(args.name).stem
        write_text_atomic(out / f"{name}.md", report.cases_markdown(name, results))
        _print(f"wrote {out / (name + '.md')} (the cases side by side)")
    return _outcome(results, "experiment")


def cmd_reproduce(args) -> int:
    from hdca_mj import rollout
    from hdca_mj.harness import experiments
    from hdca_mj.outputs import report
    from hdca_mj.util.atomic import write_text_atomic
    out = Path(args.out)
    t0 = time.perf_counter()
    world = _world(args) if args.world is not None else None
    if args.realizations is not None or args.noise is not None:
        # no video, no report.md: OUT's own are kept
        args.world = world
        return _realizations(args, ["hebbian", "bi", "hbi", "geography"], "reproduce")
    if args.video_start is None:
        from hdca_mj.suite.world import load_world
        args.video_start = load_world(world).showcase_start
    if not args.no_video:
        from hdca_mj.outputs import video
        video.check_options(args.fps, args.width, args.height)
        try:
            rollout.check_start(args.video_start, world)
        except ValueError as e:
            raise UsageError(f"--video-start: {e}") from None
    # The paper's three experiments, then geography (not in the paper: near-equal initial
    # intentions, claims reported only).
    results = experiments.run_experiments(["hebbian", "bi", "hbi", "geography"], out,
                                          workers=args.workers, resume=args.resume,
                                          progress=_print, world=world,
                                          domain_path=args.domain)
    extras = {}
    if not args.no_video:
        from hdca_mj.outputs import video
        from hdca_mj.agent.domain import load_domain
        from hdca_mj.agent.learning import load_learned
        from hdca_mj.harness.spec import domain_file
        domain = load_domain(domain_file(args.domain))
        learned = load_learned(out / "hbi.coefficients.json", domain)
        path = out / "errands.mp4"
        video.record(domain, ["AR", "ANR", "AL"], args.video_start, path, learned=learned,
                     fps=args.fps, width=args.width, height=args.height, world=world)
        extras["three-agent video (section 1 example)"] = path.name
    from hdca_mj.harness import provenance
    text = report.reproduce_markdown(results, extras) + "\n" + provenance.markdown_footer(
        _provenance_of(results))
    previous = out / "report.md"
    if previous.is_file():  # keep `hdca ablate`'s section of an earlier report
        from hdca_mj.studies.ablate import SECTION
        kept = report.section_of(previous.read_text(), SECTION)
        text = report.splice_section(text, SECTION, kept)
    write_text_atomic(out / "report.md", text)
    write_text_atomic(out / "results.md", report.results_markdown(
        [r for r in results if r["experiment"] in ("hebbian", "bi", "hbi")]))
    held = [c for r in results for c in r["claims"] if c["holds"] is not None]
    for r in results:
        for c in r["claims"]:
            _print_claim(c)
    _print(f"{sum(c['holds'] for c in held)}/{len(held)} claims hold; "
           f"{time.perf_counter() - t0:.1f} s; wrote {out / 'report.md'}")
    return _outcome(results, "reproduce")


def _provenance_of(results: list[dict]) -> dict:
    """One provenance for a report of several experiments: every input of each."""
    from hdca_mj.harness import provenance
    inputs = {}
    for r in results:
        for label, f in r["provenance"]["inputs"].items():
            if f["path"] not in {g["path"] for g in inputs.values()}:
                inputs[f"experiment {r['experiment']}" if label.startswith("experiment")
                       else label] = f
    return {**results[0]["provenance"], "command": provenance.record({})["command"],
            "inputs": inputs}


def cmd_ablate(args) -> None:
    from hdca_mj.studies import ablate as ablations
    from hdca_mj.outputs import report
    from hdca_mj.util.atomic import write_text_atomic
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out!r}: is a file; valid choices are a new or an "
                         "existing folder")
    t0, c0 = time.perf_counter(), _cpu_seconds()
    results = ablations.run(out, workers=args.workers, resume=args.resume, progress=_print)
    wall, cpu = time.perf_counter() - t0, _cpu_seconds() - c0
    from hdca_mj.harness import provenance
    text = ablations.markdown(results, f"`hdca ablate`: {len(results)} experiments, "
                                       f"{wall:.1f} s wall, {cpu:.1f} s CPU.\n\n"
                              + provenance.markdown_footer(_provenance_of(results)))
    write_text_atomic(out / "ablations.md", text)
    previous = out / "report.md"
    base = previous.read_text() if previous.is_file() else (
        "# Reproduction of Aaron & Admoni (2010): ablations\n\n(`hdca reproduce --out "
        f"{args.out}` adds the claims of section 5 here.)\n")
    write_text_atomic(previous, report.splice_section(base, ablations.SECTION, text))
    _print(ablations.table(results))
    _print(f"{len(results)} experiments; {wall:.1f} s wall, {cpu:.1f} s CPU; wrote "
           f"{out / 'ablations.md'}, {previous}")


def _cpu_seconds() -> float:
    """CPU time of this process and its finished children (the worker pool)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _couriers(args, domain) -> list[str]:
    """--agents as one to three agent kinds of the domain (one per courier)."""
    agents = [a.strip() for a in args.agents.split(",") if a.strip()]
    if not 1 <= len(agents) <= 3:
        raise UsageError(f"--agents {args.agents!r}: one to three agent kinds, e.g. AR,ANR,AL")
    for a in agents:
        domain.agent(a)
    return agents


def _video_events(text: str | None) -> list | None:
    """--events EXPERIMENT[.CASE]: the world events of an experiment (of one of its cases)."""
    if not text:
        return None
    from hdca_mj.harness import experiments
    name, _, case = text.partition(".") if not text.endswith(".toml") else (text, "", "")
    exp = experiments.load_experiment(name)
    cases = {c.case: c for c in experiments.with_cases(exp)}
    if exp.cases and case not in cases:
        raise UsageError(f"--events {text!r}: {name} has cases; valid choices are "
                         f"{', '.join(f'{name}.{c}' for c in cases)}")
    if not exp.cases and case:
        raise UsageError(f"--events {text!r}: {name} has no cases; valid choice is {name}")
    events = (cases[case] if exp.cases else exp).events
    return [e.to_dict() for e in events]


def cmd_video(args) -> int:
    from hdca_mj.outputs import video
    _suffix(args.out, ".mp4", "--out")
    video.check_options(args.fps, args.width, args.height)   # bad sizes fail before training
    domain = _domain(args)
    agents = _couriers(args, domain)
    world = _world(args)
    args.start = _starts(args, agents, world)
    from hdca_mj.rollout import make_env
    events = _video_events(args.events)
    make_env(args.start, len(agents), world=world)   # a bad start fails before any training
    _time_limit(args, domain, world)
    learned = _learned_per_agent(args, domain, agents)
    results = video.record(domain, agents, args.start, args.out, learned=learned,
                           time_limit=args.time_limit, fps=args.fps, width=args.width,
                           height=args.height, seed=args.seed, events=events, world=world)
    for r in results:
        rec = r.record
        when = (f"in {rec['completion_time_s']} s" if rec["completion_time_s"] is not None
                else f"at the {args.time_limit:g} s time limit")
        _print(f"{rec['agent']}: {rec['status']} {when}, tasks done: "
               f"{' '.join(rec['sequence']) or 'none'}")
    _print(f"wrote {args.out}")
    failed = [r.record["agent"] for r in results if r.record["status"] != "completed"]
    if failed:
        return _failed("video", f"{len(failed)} courier run(s) did not complete "
                                f"({', '.join(failed)})")
    return 0


def cmd_stress(args) -> int:
    from hdca_mj.studies import stress
    from hdca_mj.util.atomic import write_json_atomic, write_text_atomic
    domain = _domain(args)
    agents = tuple(a.strip() for a in args.agents.split(",") if a.strip()) if args.agents else ()
    for a in agents:
        kind = domain.agent(a)
        if kind.learning:
            raise UsageError(f"--agents {args.agents!r}: {a} needs learned coefficients; valid "
                             "choices are the kinds without learning: " + ", ".join(
                                 k for k, v in domain.agents.items() if not v.learning))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out!r}: is a file; valid choices are a new or an "
                         "existing folder")
    from hdca_mj.util.atomic import check_writable
    check_writable(out, folder=True)          # before the cases, not after them
    world = _world(args)
    if args.couriers > 1:
        return _stress_couriers(args, domain, out, world)
    from hdca_mj.util import limits
    n_errands = args.errand_cases * len(agents)
    _print(limits.announce(
        f"stress: {args.cases:,} navigation cases and {n_errands:,} errand cases",
        args.cases + n_errands,
        args.cases * limits.NAVIGATION_CASE_S + n_errands * limits.ERRAND_RUN_S,
        args.max_runs))                       # before the cases are drawn
    cases = stress.make_cases(args.cases, args.errand_cases, args.seed, domain, agents, world)
    results = _run_cases(stress.run_stress, cases, args, world, "stress")
    summary = stress.summarise(results)
    write_json_atomic(out / "stress.json", {"seed": args.seed, "summary": summary,
                                            "cases": results})
    text = stress.markdown(summary, args.seed)
    write_text_atomic(out / "stress.md", text)
    _print(text.rstrip())
    _print(f"wrote {out / 'stress.json'}, {out / 'stress.md'}")
    bad = sum(1 for r in results
              if r["status"] not in ("completed", "arrived") or r["contact_steps"])
    if bad:
        return _failed("stress", f"{bad} of {len(results)} case(s) did not complete or "
                                 "touched a wall")
    return 0


def _run_cases(run, cases, args, world, desc: str) -> list:
    """A stress runner (`run(cases, domain path, workers, progress, world)`) over `cases`,
    with a progress bar (or lines in a log)."""
    from hdca_mj.harness.jobs import worker_count
    from hdca_mj.harness.spec import domain_file
    from hdca_mj.util.progress import Progress
    bar = Progress(len(cases), _print, desc=desc, unit="case", lines=True)

    def progress(done, total):
        bar.update(done - bar.done)
    path = domain_file(args.domain)
    try:
        return run(cases, None if path is None else str(path),
                   worker_count(args.workers, len(cases)), progress, world)
    finally:
        bar.close()


def _stress_couriers(args, domain, out, world) -> int:
    """`hdca stress --couriers N`: encounter cases of N couriers (`hdca_mj.studies.traffic`)."""
    from hdca_mj.studies import traffic
    from hdca_mj.util import limits
    from hdca_mj.util.atomic import write_json_atomic, write_text_atomic
    n = args.couriers
    # each case runs the N couriers together, then each alone (its slow-down)
    _print(limits.announce(
        f"stress: {args.cases:,} cases of {n} couriers (families "
        f"{', '.join(traffic.FAMILIES)}), each also run courier by courier alone",
        args.cases * (n + 1), args.cases * 2 * n * limits.NAVIGATION_CASE_S, args.max_runs))
    cases = traffic.make_cases(n, args.cases, args.seed, domain, world)
    results = _run_cases(traffic.run_stress, cases, args, world, f"stress, {n} couriers")
    summary = traffic.summarise(results)
    write_json_atomic(out / "stress.json", {"seed": args.seed, "couriers": n,
                                            "summary": summary, "cases": results})
    text = traffic.markdown(summary, args.seed, n)
    write_text_atomic(out / "stress.md", text)
    _print(text.rstrip())
    _print(f"wrote {out / 'stress.json'}, {out / 'stress.md'}")
    bad = sum(1 for r in results if r["status"] != "arrived")
    if bad:
        return _failed("stress", f"{bad} of {len(results)} case(s) touched, were pinned or "
                                 "did not end in time")
    return 0


def cmd_view(args) -> None:
    from hdca_mj.adapters import view
    from hdca_mj.harness.testing import start_yaw
    from hdca_mj.rollout import make_env
    domain = _domain(args)
    agents = _couriers(args, domain)
    world = _world(args)
    args.start = _starts(args, agents, world)
    view.check_display()                             # before MuJoCo reaches for the display
    make_env(args.start, len(agents), world=world)   # a bad start fails before any training
    _time_limit(args, domain, world)
    learned = _learned_per_agent(args, domain, agents)
    view.launch(domain, agents, args.start, learned, time_limit=args.time_limit,
                start_yaw=start_yaw(args.seed), width=args.width, height=args.height,
                progress=_print, world=world)


def cmd_bench(args) -> None:
    from hdca_mj.studies import bench
    if args.setup:
        bench.run_setup(Path(args.out), sizes=args.sizes, world=args.world,
                        domain=args.domain, progress=_print)
        return
    bench.run(Path(args.out), quick=args.quick, progress=_print, sweep=args.sweep)


def cmd_world_generate(args) -> None:
    from hdca_mj.suite.generate import grid_world
    from hdca_mj.suite.world import load_world
    path = grid_world(args.rows, args.cols, pitch=args.pitch, hallway_width=args.hallway_width,
                      closed_fraction=args.closed_fraction, seed=args.seed, out_dir=args.out,
                      name=args.name, random_targets=args.random_targets)
    w = load_world(path)
    _print(f"wrote {path} and {w.mjcf.name}: {len(w.intersections)} intersections, "
           f"{len(w.hallways)} hallway segments, start {w.default_start}")


def cmd_sweep(args) -> None:
    from hdca_mj.studies import sweep
    sweep.run_sweep(args.file, Path(args.out), workers=args.workers, address=args.address,
                    resume=args.resume, serial=args.serial, say=_print,
                    max_runs=args.max_runs)


def cmd_sensitivity(args) -> None:
    from hdca_mj.studies import sensitivity
    sensitivity.run(Path(args.out), all_experiments=args.all, workers=args.workers,
                    address=args.address, resume=args.resume, serial=args.serial, say=_print,
                    seeds=args.seeds, parameters=args.params,
                    experiment_names=args.experiments)


def cmd_scenarios(args) -> int:
    from hdca_mj.studies import scenarios
    doc = scenarios.run_scenarios(args.spec, Path(args.out), workers=args.workers,
                                  engine=args.engine, address=args.address,
                                  resume=args.resume, max_runs=args.max_runs, say=_print)
    for c in doc["claims"]:
        a = c["all"]
        _print(f"  {c['id']}: holds in {a['holds_in']}/{a['of']} scenarios "
               f"[{a['ci95'][0]:.2f}, {a['ci95'][1]:.2f}]")
    return 0


def _engine_options(sp) -> None:
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--address", default=None,
                    help="a Ray cluster to attach to ('auto', HOST:PORT; default: RAY_ADDRESS, "
                         "else a local Ray instance)")
    sp.add_argument("--workers", type=_positive_int, default=2,
                    help="CPUs of the local Ray instance (ignored on a cluster)")
    sp.add_argument("--resume", action="store_true",
                    help="skip points already written with the same configuration")
    sp.add_argument("--serial", action="store_true",
                    help="run every task in this process, without Ray (same results)")


def _max_runs_option(sp) -> None:
    from hdca_mj.util.limits import DEFAULT_MAX_RUNS
    sp.add_argument("--max-runs", type=_positive_int, default=None, metavar="N",
                    help="start at most N runs: a larger request is refused before any work "
                         f"(default: {DEFAULT_MAX_RUNS:,}; the command says how many runs it "
                         "is about to start and about how long they take)")


def cmd_params(args) -> None:
    from hdca_mj.outputs import report
    _print(report.parameters_markdown(_domain(args).all_parameters()).rstrip("\n"))


def cmd_schema(args) -> int:
    """The published outputs' JSON Schemas (`hdca_mj.outputs.schemas`): one printed, all
    written to a folder, or files checked against one."""
    import json
    from hdca_mj.outputs import schemas
    from hdca_mj.util.atomic import json_text, write_text_atomic
    if args.validate:
        if args.kind is None:
            raise UsageError("--validate: name the kind of the files; valid choices are "
                             + ", ".join(schemas.MODELS))
        for path in args.validate:
            try:
                data = json.loads(Path(path).read_text())
            except (OSError, ValueError) as e:
                raise UsageError(f"{path}: not a readable JSON file ({e})") from None
            schemas.check(args.kind, data, str(path))
            _print(f"{path}: a valid {args.kind} output ({schemas.model_for(args.kind).__name__})")
        return 0
    if args.out:
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise UsageError(f"--out {args.out!r}: is a file; valid choices are a new or an "
                             "existing folder")
        out.mkdir(parents=True, exist_ok=True)
        kinds = [args.kind] if args.kind else list(schemas.MODELS)
        written = []
        for kind in kinds:
            path = out / f"{kind}.schema.json"
            write_text_atomic(path, json_text(schemas.json_schema(kind), path))
            written.append(str(path))
        _print("wrote " + ", ".join(written))
        return 0
    if args.kind is None:
        for kind, model in schemas.MODELS.items():
            _print(f"{kind:13s}{model.what}: {schemas.FILES[kind]}")
        return 0
    _print(json_text(schemas.json_schema(args.kind)).rstrip("\n"))
    return 0


def _whole_number(minimum: int):
    """An argparse type: a whole number >= `minimum`."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or v < minimum:
            raise argparse.ArgumentTypeError(f"{text!r}: a whole number >= {minimum}")
        return v
    return parse


_positive_int = _whole_number(1)
_non_negative_int = _whole_number(0)


def _seed(text: str) -> int:
    """A whole number >= 0 (a seed)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: a whole number >= 0")
    return value


def _seed_list(text: str) -> tuple[int, ...]:
    """A comma-separated list of distinct whole numbers >= 0."""
    try:
        seeds = tuple(int(t) for t in text.split(","))
    except ValueError:
        seeds = ()
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(
            f"{text!r}: distinct whole numbers >= 0, comma-separated (e.g. 0 or 0,1,2)")
    return seeds


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: a number > 0") from None
    if not np.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: a number > 0")
    return v


def _time_limit_arg(text: str) -> "float | str":
    """--time-limit: seconds > 0, or auto (from the world: hdca_mj.time_limit)."""
    if text == "auto":
        return text
    try:
        return _positive_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text!r}: a number of seconds > 0 or auto") from None


def _time_limit(args, domain, world) -> None:
    """`--time-limit auto` resolved to seconds from the world (printed), in place."""
    from hdca_mj import time_limit
    try:
        args.time_limit, line = time_limit.resolve(args.time_limit, domain, world, args.start)
    except time_limit.TimeLimitError as e:
        raise UsageError(str(e)) from None
    if line:
        _print(line)


def _even_size(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v % 2 or not 64 <= v <= MAX_VIDEO_SIZE:
        raise argparse.ArgumentTypeError(f"{text!r}: an even number of pixels, "
                                         f"64..{MAX_VIDEO_SIZE}")
    return v


EXIT_CODES = """exit codes:
  0    everything asked for holds (every run completed, every thresholded claim holds)
  1    a run failed or timed out, or a thresholded claim does not hold (the outputs are
       written; the last line, on stderr, says what failed)
  2    bad input (a one-line error naming the field, the file and the valid choices)
  130  interrupted (SIGINT), 143 terminated (SIGTERM): nothing half-written"""


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """--help shows each option's default (unless its help already says it, or there is
    none: None, a flag's False), and the epilog as written."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if (action.option_strings and not any(default is x for x in (None, False, argparse.SUPPRESS))
                and "default" not in text):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """argparse with the project's one-line errors (no usage block); exit code 2; --help
    shows defaults and the exit codes."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Formatter)
        kwargs.setdefault("epilog", EXIT_CODES)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def parser() -> argparse.ArgumentParser:
    from hdca_mj import __version__
    p = _Parser(prog="hdca", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"hdca {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           parser_class=_Parser)

    def video_options(sp, default_width=640, default_height=480):
        sp.add_argument("--fps", type=_positive_int, default=20, help="frames per second")
        sp.add_argument("--width", type=_even_size, default=default_width, help="pixels")
        sp.add_argument("--height", type=_even_size, default=default_height, help="pixels")

    def world_options(sp):
        sp.add_argument("--world", default=None,
                        help="world: office, clinic, a NAME.world.toml or NAME.xml (default: "
                             "the experiment file's, else office)")
        sp.add_argument("--domain", default=None,
                        help="domain: a name in tasks/ or a .toml file (default: the "
                             "experiment file's, else tasks/office_errands.toml)")

    def common(sp):
        world_options(sp)
        sp.add_argument("--coefficients", default=None,
                        help="learned coefficients (JSON written by training)")
        sp.add_argument("--train", default=None, metavar="EXPERIMENT",
                        help="without --coefficients, train a learner with this experiment "
                             "(a name or file; default: the experiment that defines it)")
        sp.add_argument("--time-limit", type=_time_limit_arg, default=150.0,
                        help="seconds, or auto: from the route through the errands "
                             "(assets/time_limit.toml)")
        sp.add_argument("--seed", type=_seed, default=0,
                        help="start heading: 0 faces east, others draw one from the seed")

    sp = sub.add_parser("run", help="one agent's errand run")
    sp.add_argument("--agent", required=True, help="AR, ANR, AL, AH, ANH, ABI, ANBI")
    sp.add_argument("--start", default=None,
                    help="an intersection of the world or 'x,y' (m); default the world's "
                         "default_start")
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--video", default=None, help="also write an MP4 of the run here")
    common(sp)
    video_options(sp)
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("train", help="run an experiment's training; write its coefficients")
    sp.add_argument("name", help="hebbian, bi, hbi, or an experiment file")
    sp.add_argument("--out", required=True, help="coefficients file to write (JSON)")
    world_options(sp)
    sp.set_defaults(func=cmd_train)

    sp = sub.add_parser("experiment", help="train, test and summarise one experiment")
    sp.add_argument("name", help="hebbian, bi, hbi, or an experiment file")
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--workers", type=_positive_int, default=2,
                    help="worker processes for the test runs")
    sp.add_argument("--resume", action="store_true", help="skip runs already written")
    _realization_options(sp)
    world_options(sp)
    sp.set_defaults(func=cmd_experiment)

    sp = sub.add_parser("reproduce", help="all three experiments and report.md (the main job)")
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--workers", type=_positive_int, default=2)
    sp.add_argument("--resume", action="store_true", help="skip runs already written")
    sp.add_argument("--no-video", action="store_true", help="skip the three-agent video")
    sp.add_argument("--video-start", default=None,
                    help="start of the three-agent video (default: the world's showcase_start)")
    _realization_options(sp)
    world_options(sp)
    video_options(sp)
    sp.set_defaults(func=cmd_reproduce)

    sp = sub.add_parser("ablate", help="experiments/ablations/*.toml: what carries each "
                        "result -> DIR/ablations.md and DIR/report.md")
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--workers", type=_positive_int, default=2)
    sp.add_argument("--resume", action="store_true", help="skip runs already written")
    sp.set_defaults(func=cmd_ablate)

    sp = sub.add_parser("video", help="agents as couriers of one scene, with the activation panel")
    sp.add_argument("--agents", default="AR,ANR,AL", help="comma-separated agent kinds (1-3)")
    sp.add_argument("--start", default=None, help="default: the world's showcase_start")
    sp.add_argument("--starts", nargs="+", default=None, metavar="START",
                    help="one start per agent: intersection names or x,y points")
    sp.add_argument("--out", default="errands.mp4", help="MP4 file to write")
    sp.add_argument("--events", default=None, metavar="EXPERIMENT[.CASE]",
                    help="the world events of an experiment's case, e.g. "
                         "interruptions.payroll_closed (drawn on the map)")
    common(sp)
    video_options(sp)
    sp.set_defaults(func=cmd_video)

    sp = sub.add_parser("stress", help="navigation stress: random starts, headings, goal switches")
    sp.add_argument("--out", required=True, help="output folder (stress.json, stress.md)")
    sp.add_argument("--cases", type=_non_negative_int, default=500,
                    help="navigation cases (random free start and heading, goal switched "
                         "mid-route)")
    sp.add_argument("--errand-cases", type=_non_negative_int, default=50,
                    help="errand runs per agent kind of --agents from random starts and headings")
    sp.add_argument("--agents", default="AR,ANR", help="agent kinds for the errand cases")
    sp.add_argument("--couriers", type=int, choices=(1, 2, 3), default=1,
                    help="2 or 3: --cases encounter cases of that many couriers (head-on, "
                         "swaps, crossings, following, one target for all, random), each "
                         "courier's time against a lone courier's; --errand-cases and "
                         "--agents are for one courier")
    sp.add_argument("--seed", type=_seed, default=0, help="draws every case")
    sp.add_argument("--workers", type=_positive_int, default=2)
    _max_runs_option(sp)
    world_options(sp)
    sp.set_defaults(func=cmd_stress)
    sp = sub.add_parser("view", help="interactive viewer with the agents (needs a display)")
    sp.add_argument("--agents", default="AR,ANR,AL", help="comma-separated agent kinds (1-3)")
    sp.add_argument("--start", default=None, help="default: the world's showcase_start")
    sp.add_argument("--starts", nargs="+", default=None, metavar="START",
                    help="one start per agent: intersection names or x,y points")
    common(sp)
    sp.add_argument("--width", type=_even_size, default=1024)
    sp.add_argument("--height", type=_even_size, default=768)
    sp.set_defaults(func=cmd_view)

    sp = sub.add_parser("bench", help="speed figures as ratios measured in one run")
    sp.add_argument("--out", required=True, help="folder for bench.json")
    sp.add_argument("--quick", action="store_true", help="fewer repetitions")
    sp.add_argument("--sweep", action="store_true",
                    help="also the sweep figures on Ray (about 2 minutes; the sweep extra)")
    sp.add_argument("--setup", action="store_true",
                    help="only the setup figures: seconds from make_env to the first "
                         "observation and the planner, and peak memory, of generated "
                         "square worlds (--sizes) and of --world")
    sp.add_argument("--sizes", type=lambda t: [_positive_int(x) for x in t.split(",")],
                    default=[8, 16, 32], metavar="N[,N...]",
                    help="with --setup: generated N x N worlds")
    world_options(sp)
    sp.set_defaults(func=cmd_bench)

    sp = sub.add_parser("world", help="world files: generate a grid office")
    wsub = sp.add_subparsers(dest="world_command", required=True, metavar="WORLD_COMMAND",
                             parser_class=_Parser)
    sp = wsub.add_parser("generate", help="a grid office of N x M intersections (the office's "
                         "targets, errands and obstacles, scaled) -> DIR/NAME.xml and "
                         "DIR/NAME.world.toml")
    sp.add_argument("--rows", type=_whole_number(2), required=True,
                    help="intersections north-south")
    sp.add_argument("--cols", type=_whole_number(2), required=True,
                    help="intersections west-east")
    sp.add_argument("--seed", type=_seed, default=0, help="draws the closed hallways")
    sp.add_argument("--closed-fraction", type=float, default=0.0,
                    help="share of hallway segments closed, in [0, 1) (the graph stays "
                         "connected)")
    sp.add_argument("--pitch", type=_positive_float, default=6.0,
                    help="m between intersections")
    sp.add_argument("--hallway-width", type=_positive_float, default=2.0, help="m")
    sp.add_argument("--random-targets", action="store_true",
                    help="the five targets on random hallway segments, drawn from --seed "
                         "(default: the office's places, scaled)")
    sp.add_argument("--name", default=None, help="file names (default: gridNxM[_sS][_rt])")
    sp.add_argument("--out", required=True, help="output folder")
    sp.set_defaults(func=cmd_world_generate, command="world generate")

    sp = sub.add_parser("sweep", help="a parameter sweep (sweep file) on Ray")
    sp.add_argument("file", help="a sweep file (TOML), or anbi, gamma (experiments/sweeps/)")
    _engine_options(sp)
    _max_runs_option(sp)
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("scenarios", help="where the claims generalize: a scenario file's "
                        "worlds x priority profiles x realizations, on one job engine")
    sp.add_argument("spec", help="a scenario file (TOML), or generalize "
                    "(experiments/scenarios/)")
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--workers", type=_positive_int, default=2,
                    help="worker processes (local) or CPUs of the local Ray instance")
    sp.add_argument("--engine", choices=["local", "ray"], default="local",
                    help="local: this process (1 worker) or a process pool; ray: Ray (the "
                         "sweep extra); the same results on each")
    sp.add_argument("--address", default=None,
                    help="with --engine ray: a Ray cluster ('auto', HOST:PORT; default: "
                         "RAY_ADDRESS, else a local instance)")
    sp.add_argument("--resume", action="store_true",
                    help="reuse trainings and runs already written with the same settings")
    _max_runs_option(sp)
    sp.set_defaults(func=cmd_scenarios)

    sp = sub.add_parser("sensitivity", help="the atlas: every reconstructed parameter x0.8, "
                        "x1.25 against the claims")
    sp.add_argument("--all", action="store_true", help="5.1 and 5.2 too (default: 5.3)")
    sp.add_argument("--seeds", type=_seed_list, default=None,
                    help="test seeds (headings) instead of the experiments' own, e.g. 0 "
                         "(one heading per start, a third of the runs) or 0,1,2")
    sp.add_argument("--experiments", type=lambda s: [x for x in s.split(",") if x],
                    default=None, metavar="NAME[,NAME...]",
                    help="experiments (names or files) instead of hbi (or, with --all, "
                         "hebbian, bi, hbi)")
    sp.add_argument("--params", type=lambda s: [x for x in s.split(",") if x], default=None,
                    metavar="NAME[,NAME...]",
                    help="change only these parameters (dotted names as `hdca params` lists "
                         "them, e.g. navigation.speed,gamma; default: every one)")
    _engine_options(sp)
    sp.set_defaults(func=cmd_sensitivity)

    from hdca_mj.outputs.schemas import MODELS
    sp = sub.add_parser("schema", help="the JSON Schemas of the outputs (run records, "
                        "experiment results, coefficients, robust.json); check files")
    sp.add_argument("kind", nargs="?", choices=list(MODELS), default=None,
                    help="the output: " + ", ".join(MODELS) + " (default: list them)")
    sp.add_argument("--out", default=None, metavar="DIR",
                    help="write KIND.schema.json (every kind without KIND) into DIR")
    sp.add_argument("--validate", nargs="+", default=None, metavar="FILE",
                    help="check FILEs against KIND's model (exit 2 at the first that fails)")
    sp.set_defaults(func=cmd_schema)

    sp = sub.add_parser("params", help="every reconstructed parameter as a Markdown table")
    sp.add_argument("--domain", default=None,
                    help="domain: a name in tasks/ or a .toml file (default: office_errands)")
    sp.set_defaults(func=cmd_params)
    return p


_SIGNALLED: list[int] = []


def _on_signal(signum, frame):
    """SIGINT and SIGTERM end the command with one line (exit 130 / 143), whatever handler
    the command was started with (a shell starts background jobs with SIGINT ignored)."""
    _SIGNALLED.append(signum)
    raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


def _signal_exit(command: str) -> int:
    if _SIGNALLED and _SIGNALLED[0] == signal.SIGINT:
        print(f"hdca {command}: interrupted", file=sys.stderr)
        return 130
    print(f"hdca {command}: terminated", file=sys.stderr)
    return 143


# Options whose value may start with "-" (a point west or south of the origin: --start
# -0.5,10), which argparse would read as an option.
_POINT_OPTIONS = ("--start", "--video-start")
_MUJOCO_GL = ("egl", "osmesa", "glfw", "")


def _join_point_values(argv: list[str]) -> list[str]:
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in _POINT_OPTIONS and i + 1 < len(argv) and argv[i + 1][:1] == "-" and \
                argv[i + 1][1:2].isdigit():
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


# The commands that write an output folder (--out DIR) and those that write an output file.
_FOLDER_OUTPUTS = ("run", "experiment", "reproduce", "ablate", "stress", "bench",
                   "world generate", "sweep", "sensitivity", "scenarios")
_FILE_OUTPUTS = ("train", "video")


def _outputs(args) -> list[tuple[str, bool]]:
    """The outputs a command writes, as (path, is a folder): each is locked while it runs."""
    out = getattr(args, "out", None)
    if not out:
        return []
    if args.command in _FOLDER_OUTPUTS:
        outputs = [(out, True)]
        if args.command == "run" and args.video:
            outputs.append((args.video, False))
        return outputs
    return [(out, False)] if args.command in _FILE_OUTPUTS else []


def main(argv: list[str] | None = None) -> int:
    from hdca_mj.agent.domain import DomainError
    from hdca_mj.util.atomic import OutputError
    argv = _join_point_values(list(sys.argv[1:] if argv is None else argv))
    # GLFW's own warning when no window system answers (MuJoCo's GLFW backend meets it on
    # import): `hdca view` says so in one line instead (adapters.view.check_display).
    import warnings
    warnings.filterwarnings("ignore", message=r"\(\d+\) b'(X11|Wayland)")
    gl = os.environ.get("MUJOCO_GL", "")
    if gl.lower() not in _MUJOCO_GL:
        print(f"hdca: error: MUJOCO_GL={gl}: valid choices are egl, osmesa, glfw (or unset)",
              file=sys.stderr)
        return 2
    try:
        args = parser().parse_args(argv)
    except SystemExit as e:  # --help, or an argparse error already printed
        return 0 if e.code is None else e.code if isinstance(e.code, int) else 2
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    _SIGNALLED.clear()
    try:
        with contextlib.ExitStack() as held:   # one command per output (util.lock)
            from hdca_mj.util import lock
            what = " ".join(["hdca", *argv])[:200]
            for path, folder in _outputs(args):
                held.enter_context(lock.holding(path, folder, what, _print))
            code = args.func(args) or 0
    except (UsageError, DomainError, ValueError, OutputError) as e:
        if _SIGNALLED:   # e.g. ffmpeg, in the same process group, died of the signal first
            return _signal_exit(args.command)
        print(f"hdca {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # stdout closed early (`hdca params | head`): not an error of ours
        try:  # so that the interpreter's final flush of stdout does not fail again
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 1
    except OSError as e:  # e.g. --out or --domain names a folder/file of the wrong kind
        where = f"{e.filename}: " if e.filename else ""
        print(f"hdca {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _SIGNALLED.append(signal.SIGINT)
        return _signal_exit(args.command)
    except Terminated:
        _SIGNALLED.append(signal.SIGTERM)
        return _signal_exit(args.command)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return code


if __name__ == "__main__":
    sys.exit(main())
