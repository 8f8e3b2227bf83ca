"""The commands that run the paper's machinery: run, train, experiment, reproduce,
ablate."""
from __future__ import annotations

import time
from pathlib import Path

from hdca_mj.cli.common import (UsageError, check_suffix, cpu_seconds, domain_of,
                                exit_code, fail, learned_for, positive_int, provenance_of,
                                resolve_time_limit, run_options, say, say_claim, start_of,
                                video_options, world_of, world_options)


def cmd_run(args) -> int:
    from hdca_mj import rollout, traces
    from hdca_mj.outputs import plots
    from hdca_mj.util.atomic import atomic_paths, json_text
    from hdca_mj.harness.testing import start_yaw
    domain = domain_of(args)
    domain.agent(args.agent)
    world = world_of(args)
    args.start = start_of(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out!r}: is a file; valid choices are a new or an "
                         "existing folder")
    from hdca_mj.util.atomic import check_writable
    check_writable(out, folder=True)          # before the run, not after it
    video_path = check_suffix(args.video, ".mp4", "--video") if args.video else None
    if video_path:
        from hdca_mj.outputs import video
        video.check_options(args.fps, args.width, args.height)
    resolve_time_limit(args, domain, world)
    env = rollout.make_env(args.start, 1, args.time_limit, start_yaw(args.seed),
                           domain.param("cognition", "dt"), world=world)
    rollout.check_domain_world(domain, env.physics.world_map())
    learned = learned_for(args, domain, [args.agent])[0]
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
    say(f"{r['agent']} from {r['start']}: {r['status']} {when}; "
           f"tasks {tasks or 'none'}; {rollout.redundancy_text(r)}; min clearance {clearance}"
           + (f"; {r['reason']}" if r.get("reason") else ""))
    say("wrote " + ", ".join(map(str, paths)))
    if r["status"] != "completed":
        return fail("run", f"the run did not complete ({r['status']}"
                       + (f": {r['reason']}" if r.get("reason") else "") + ")")
    return 0


def cmd_train(args) -> None:
    from hdca_mj.harness import experiments
    from hdca_mj.outputs import plots
    from hdca_mj.util.atomic import write_json_atomic
    out = check_suffix(args.out, ".json", "--out")
    if out.is_dir():
        raise UsageError(f"--out {args.out!r}: is a folder; valid choices are a .json file")
    from hdca_mj.util.atomic import check_writable
    check_writable(out)                       # before the training, not after it
    exp = experiments.load_experiment(args.name, args.world, args.domain)
    from hdca_mj.harness import provenance
    learned = experiments.train(exp, say)
    learned["provenance"] = provenance.record(provenance.experiment_inputs(exp))
    from hdca_mj.outputs import schemas
    schemas.check("coefficients", learned, str(out))
    write_json_atomic(out, learned)
    written = [out]
    if exp.method != "hebbian":
        png = out.with_suffix(".training.png")
        plots.learning_curve(learned["training"], png)
        written.append(png)
    say(f"wrote {', '.join(map(str, written))}")



def realization_options(sp) -> None:
    sp.add_argument("--realizations", type=positive_int, default=None, metavar="N",
                    help="N realizations under seeded noise (training and tests repeated "
                         "in each), in OUT/realizations/rK/, and the robust summary "
                         "OUT/robust.json, OUT/robust.md; default: the one deterministic run")
    sp.add_argument("--noise", choices=("numerical", "default"), default=None,
                    help="the noise of the realizations (assets/noise.toml): numerical, a "
                         "start jitter of about 1 mm (the default), or default, the default "
                         "noise levels of sensors, pose, wheels and start")


def realizations(args, names: list[str], what: str) -> int | None:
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
        progress=say, world=args.world, domain_path=args.domain)
    failed = []
    for e in robust["experiments"]:
        for c in e["claims"]:
            if not c["thresholded"]:
                continue
            mark = "holds robustly" if c["robust"] else "NOT ROBUST"
            say(f"  [{mark}] {e['experiment']} {c['id']}: holds in {c['holds_in']}/"
                   f"{c['of']} (95% CI {c['ci95'][0]:.2f}-{c['ci95'][1]:.2f})")
            if not c["robust"]:
                failed.append(f"{e['experiment']}:{c['id']}")
    say(f"wrote {out / 'robust.json'}, {out / 'robust.md'} ({args.realizations} "
           f"realizations, noise {level}, in {out / 'realizations'})")
    if failed:
        return fail(what, f"{len(failed)} claim(s) do not hold robustly "
                             f"({', '.join(failed)})")
    return 0


def cmd_experiment(args) -> int:
    from hdca_mj.harness import experiments
    from hdca_mj.harness import team
    from hdca_mj.harness.spec import is_team_experiment
    if is_team_experiment(args.name):             # several couriers, one errand list
        return team_experiment(args, team)
    code = realizations(args, [args.name], "experiment")
    if code is not None:
        return code
    out = Path(args.out)
    # One result, or one per case of an experiment with cases (NAME.CASE).
    results = experiments.run_experiments([args.name], out, workers=args.workers,
                                          resume=args.resume, progress=say,
                                          world=args.world, domain_path=args.domain)
    for result in results:
        if len(results) > 1:
            say(f"{result['experiment']}:")
        for c in result["claims"]:
            say_claim(c)
        say(f"wrote {out / (result['experiment'] + '.json')}, "
               f"{out / (result['experiment'] + '.md')}")
    if any("case" in r for r in results):
        from hdca_mj.outputs import report
        from hdca_mj.util.atomic import write_text_atomic
        name = experiments.experiment_path(args.name).stem
        write_text_atomic(out / f"{name}.md", report.cases_markdown(name, results))
        say(f"wrote {out / (name + '.md')} (the cases side by side)")
    return exit_code(results, "experiment")


def team_experiment(args, team) -> int:
    """`hdca experiment` of a team experiment (`hdca_mj.harness.team`)."""
    if args.realizations or args.resume or args.world or args.domain:
        raise UsageError(f"{args.name}: a team experiment takes --out and --workers only "
                         "(its world and domain are in its [team] table; no --realizations, "
                         "--resume, --world, --domain)")
    out = Path(args.out)
    result = team.run(args.name, out, workers=args.workers, progress=say)
    for c in result["claims"]:
        say_claim(c)
    say(f"{len(result['runs'])} team runs in {result['wall_s']:.0f} s; wrote "
        f"{out / (result['experiment'] + '.json')}, {out / (result['experiment'] + '.md')}")
    return exit_code([result], "experiment")


def cmd_reproduce(args) -> int:
    from hdca_mj import rollout
    from hdca_mj.harness import experiments
    from hdca_mj.outputs import report
    from hdca_mj.util.atomic import write_text_atomic
    out = Path(args.out)
    t0 = time.perf_counter()
    world = world_of(args) if args.world is not None else None
    if args.realizations is not None or args.noise is not None:
        # no video, no report.md: OUT's own are kept
        args.world = world
        return realizations(args, ["hebbian", "bi", "hbi", "geography"], "reproduce")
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
                                          progress=say, world=world,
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
        provenance_of(results))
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
            say_claim(c)
    say(f"{sum(c['holds'] for c in held)}/{len(held)} claims hold; "
           f"{time.perf_counter() - t0:.1f} s; wrote {out / 'report.md'}")
    return exit_code(results, "reproduce")



def cmd_ablate(args) -> None:
    from hdca_mj.studies import ablate as ablations
    from hdca_mj.outputs import report
    from hdca_mj.util.atomic import write_text_atomic
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out!r}: is a file; valid choices are a new or an "
                         "existing folder")
    t0, c0 = time.perf_counter(), cpu_seconds()
    results = ablations.run(out, workers=args.workers, resume=args.resume, progress=say)
    wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    from hdca_mj.harness import provenance
    text = ablations.markdown(results, f"`hdca ablate`: {len(results)} experiments, "
                                       f"{wall:.1f} s wall, {cpu:.1f} s CPU.\n\n"
                              + provenance.markdown_footer(provenance_of(results)))
    write_text_atomic(out / "ablations.md", text)
    previous = out / "report.md"
    base = previous.read_text() if previous.is_file() else (
        "# Reproduction of Aaron & Admoni (2010): ablations\n\n(`hdca reproduce --out "
        f"{args.out}` adds the claims of section 5 here.)\n")
    write_text_atomic(previous, report.splice_section(base, ablations.SECTION, text))
    say(ablations.table(results))
    say(f"{len(results)} experiments; {wall:.1f} s wall, {cpu:.1f} s CPU; wrote "
           f"{out / 'ablations.md'}, {previous}")



def register(sub) -> None:
    sp = sub.add_parser("run", help="one agent's errand run")
    sp.add_argument("--agent", required=True, help="AR, ANR, AL, AH, ANH, ABI, ANBI")
    sp.add_argument("--start", default=None,
                    help="an intersection of the world or 'x,y' (m); default the world's "
                         "default_start")
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--video", default=None, help="also write an MP4 of the run here")
    run_options(sp)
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
    sp.add_argument("--workers", type=positive_int, default=2,
                    help="worker processes for the test runs")
    sp.add_argument("--resume", action="store_true", help="skip runs already written")
    realization_options(sp)
    world_options(sp)
    sp.set_defaults(func=cmd_experiment)

    sp = sub.add_parser("reproduce", help="all three experiments and report.md (the main job)")
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--workers", type=positive_int, default=2)
    sp.add_argument("--resume", action="store_true", help="skip runs already written")
    sp.add_argument("--no-video", action="store_true", help="skip the three-agent video")
    sp.add_argument("--video-start", default=None,
                    help="start of the three-agent video (default: the world's showcase_start)")
    realization_options(sp)
    world_options(sp)
    video_options(sp)
    sp.set_defaults(func=cmd_reproduce)

    sp = sub.add_parser("ablate", help="experiments/ablations/*.toml: what carries each "
                        "result -> DIR/ablations.md and DIR/report.md")
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--workers", type=positive_int, default=2)
    sp.add_argument("--resume", action="store_true", help="skip runs already written")
    sp.set_defaults(func=cmd_ablate)
