"""The studies' commands: stress, bench, world generate, sweep, scenarios, sensitivity."""
from __future__ import annotations

from pathlib import Path

from hdca_mj.cli.common import (UsageError, domain_of, engine_options, fail,
                                max_runs_option, non_negative_int, positive_float,
                                positive_int, say, seed_arg, seed_list_arg, whole_number,
                                world_of, world_options)


def cmd_stress(args) -> int:
    from hdca_mj.studies import stress
    from hdca_mj.util.atomic import write_json_atomic, write_text_atomic
    domain = domain_of(args)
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
    world = world_of(args)
    if args.couriers > 1:
        return stress_couriers(args, domain, out, world)
    from hdca_mj.util import limits
    n_errands = args.errand_cases * len(agents)
    say(limits.announce(
        f"stress: {args.cases:,} navigation cases and {n_errands:,} errand cases",
        args.cases + n_errands,
        args.cases * limits.NAVIGATION_CASE_S + n_errands * limits.ERRAND_RUN_S,
        args.max_runs))                       # before the cases are drawn
    cases = stress.make_cases(args.cases, args.errand_cases, args.seed, domain, agents, world)
    results = run_cases(stress.run_stress, cases, args, world, "stress")
    summary = stress.summarise(results)
    write_json_atomic(out / "stress.json", {"seed": args.seed, "summary": summary,
                                            "cases": results})
    text = stress.markdown(summary, args.seed)
    write_text_atomic(out / "stress.md", text)
    say(text.rstrip())
    say(f"wrote {out / 'stress.json'}, {out / 'stress.md'}")
    bad = sum(1 for r in results
              if r["status"] not in ("completed", "arrived") or r["contact_steps"])
    if bad:
        return fail("stress", f"{bad} of {len(results)} case(s) did not complete or "
                                 "touched a wall")
    return 0


def run_cases(run, cases, args, world, desc: str) -> list:
    """A stress runner (`run(cases, domain path, workers, progress, world)`) over `cases`,
    with a progress bar (or lines in a log)."""
    from hdca_mj.harness.jobs import worker_count
    from hdca_mj.harness.spec import domain_file
    from hdca_mj.util.progress import Progress
    bar = Progress(len(cases), say, desc=desc, unit="case", lines=True)

    def progress(done, total):
        bar.update(done - bar.done)
    path = domain_file(args.domain)
    try:
        return run(cases, None if path is None else str(path),
                   worker_count(args.workers, len(cases)), progress, world)
    finally:
        bar.close()


def stress_couriers(args, domain, out, world) -> int:
    """`hdca stress --couriers N`: encounter cases of N couriers (`hdca_mj.studies.traffic`)."""
    from hdca_mj.studies import traffic
    from hdca_mj.util import limits
    from hdca_mj.util.atomic import write_json_atomic, write_text_atomic
    n = args.couriers
    # each case runs the N couriers together, then each alone (its slow-down)
    say(limits.announce(
        f"stress: {args.cases:,} cases of {n} couriers (families "
        f"{', '.join(traffic.FAMILIES)}), each also run courier by courier alone",
        args.cases * (n + 1), args.cases * 2 * n * limits.NAVIGATION_CASE_S, args.max_runs))
    cases = traffic.make_cases(n, args.cases, args.seed, domain, world)
    results = run_cases(traffic.run_stress, cases, args, world, f"stress, {n} couriers")
    summary = traffic.summarise(results)
    write_json_atomic(out / "stress.json", {"seed": args.seed, "couriers": n,
                                            "summary": summary, "cases": results})
    text = traffic.markdown(summary, args.seed, n)
    write_text_atomic(out / "stress.md", text)
    say(text.rstrip())
    say(f"wrote {out / 'stress.json'}, {out / 'stress.md'}")
    bad = sum(1 for r in results if r["status"] != "arrived")
    if bad:
        return fail("stress", f"{bad} of {len(results)} case(s) touched, were pinned or "
                                 "did not end in time")
    return 0



def cmd_bench(args) -> None:
    from hdca_mj.studies import bench
    if args.setup:
        bench.run_setup(Path(args.out), sizes=args.sizes, world=args.world,
                        domain=args.domain, progress=say)
        return
    bench.run(Path(args.out), quick=args.quick, progress=say, sweep=args.sweep)


def cmd_world_generate(args) -> None:
    from hdca_mj.suite.generate import grid_world
    from hdca_mj.suite.world import load_world
    path = grid_world(args.rows, args.cols, pitch=args.pitch, hallway_width=args.hallway_width,
                      closed_fraction=args.closed_fraction, seed=args.seed, out_dir=args.out,
                      name=args.name, random_targets=args.random_targets)
    w = load_world(path)
    say(f"wrote {path} and {w.mjcf.name}: {len(w.intersections)} intersections, "
           f"{len(w.hallways)} hallway segments, start {w.default_start}")


def cmd_sweep(args) -> None:
    from hdca_mj.studies import sweep
    sweep.run_sweep(args.file, Path(args.out), workers=args.workers, address=args.address,
                    resume=args.resume, serial=args.serial, say=say,
                    max_runs=args.max_runs)


def cmd_sensitivity(args) -> None:
    from hdca_mj.studies import sensitivity
    sensitivity.run(Path(args.out), all_experiments=args.all, workers=args.workers,
                    address=args.address, resume=args.resume, serial=args.serial, say=say,
                    seeds=args.seeds, parameters=args.params,
                    experiment_names=args.experiments)



def cmd_scenarios(args) -> int:
    from hdca_mj.studies import scenarios
    doc = scenarios.run_scenarios(args.spec, Path(args.out), workers=args.workers,
                                  engine=args.engine, address=args.address,
                                  resume=args.resume, max_runs=args.max_runs, say=say)
    for c in doc["claims"]:
        a = c["all"]
        say(f"  {c['id']}: holds in {a['holds_in']}/{a['of']} scenarios "
            f"[{a['ci95'][0]:.2f}, {a['ci95'][1]:.2f}]")
    return 0


def register(sub, parser_class) -> None:
    sp = sub.add_parser("stress", help="navigation stress: random starts, headings, goal switches")
    sp.add_argument("--out", required=True, help="output folder (stress.json, stress.md)")
    sp.add_argument("--cases", type=non_negative_int, default=500,
                    help="navigation cases (random free start and heading, goal switched "
                         "mid-route)")
    sp.add_argument("--errand-cases", type=non_negative_int, default=50,
                    help="errand runs per agent kind of --agents from random starts and headings")
    sp.add_argument("--agents", default="AR,ANR", help="agent kinds for the errand cases")
    sp.add_argument("--couriers", type=int, choices=(1, 2, 3), default=1,
                    help="2 or 3: --cases encounter cases of that many couriers (head-on, "
                         "swaps, crossings, following, one target for all, random), each "
                         "courier's time against a lone courier's; --errand-cases and "
                         "--agents are for one courier")
    sp.add_argument("--seed", type=seed_arg, default=0, help="draws every case")
    sp.add_argument("--workers", type=positive_int, default=2)
    max_runs_option(sp)
    world_options(sp)
    sp.set_defaults(func=cmd_stress)
    sp = sub.add_parser("bench", help="speed figures as ratios measured in one run")
    sp.add_argument("--out", required=True, help="folder for bench.json")
    sp.add_argument("--quick", action="store_true", help="fewer repetitions")
    sp.add_argument("--sweep", action="store_true",
                    help="also the sweep figures on Ray (about 2 minutes; the sweep extra)")
    sp.add_argument("--setup", action="store_true",
                    help="only the setup figures: seconds from make_env to the first "
                         "observation and the planner, and peak memory, of generated "
                         "square worlds (--sizes) and of --world")
    sp.add_argument("--sizes", type=lambda t: [positive_int(x) for x in t.split(",")],
                    default=[8, 16, 32], metavar="N[,N...]",
                    help="with --setup: generated N x N worlds")
    world_options(sp)
    sp.set_defaults(func=cmd_bench)

    sp = sub.add_parser("world", help="world files: generate a grid office")
    wsub = sp.add_subparsers(dest="world_command", required=True, metavar="WORLD_COMMAND",
                             parser_class=parser_class)
    sp = wsub.add_parser("generate", help="a grid office of N x M intersections (the office's "
                         "targets, errands and obstacles, scaled) -> DIR/NAME.xml and "
                         "DIR/NAME.world.toml")
    sp.add_argument("--rows", type=whole_number(2), required=True,
                    help="intersections north-south")
    sp.add_argument("--cols", type=whole_number(2), required=True,
                    help="intersections west-east")
    sp.add_argument("--seed", type=seed_arg, default=0, help="draws the closed hallways")
    sp.add_argument("--closed-fraction", type=float, default=0.0,
                    help="share of hallway segments closed, in [0, 1) (the graph stays "
                         "connected)")
    sp.add_argument("--pitch", type=positive_float, default=6.0,
                    help="m between intersections")
    sp.add_argument("--hallway-width", type=positive_float, default=2.0, help="m")
    sp.add_argument("--random-targets", action="store_true",
                    help="the five targets on random hallway segments, drawn from --seed "
                         "(default: the office's places, scaled)")
    sp.add_argument("--name", default=None, help="file names (default: gridNxM[_sS][_rt])")
    sp.add_argument("--out", required=True, help="output folder")
    sp.set_defaults(func=cmd_world_generate, command="world generate")

    sp = sub.add_parser("sweep", help="a parameter sweep (sweep file) on Ray")
    sp.add_argument("file", help="a sweep file (TOML), or anbi, gamma (experiments/sweeps/)")
    engine_options(sp)
    max_runs_option(sp)
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("scenarios", help="where the claims generalize: a scenario file's "
                        "worlds x priority profiles x realizations, on one job engine")
    sp.add_argument("spec", help="a scenario file (TOML), or generalize "
                    "(experiments/scenarios/)")
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--workers", type=positive_int, default=2,
                    help="worker processes (local) or CPUs of the local Ray instance")
    sp.add_argument("--engine", choices=["local", "ray"], default="local",
                    help="local: this process (1 worker) or a process pool; ray: Ray (the "
                         "sweep extra); the same results on each")
    sp.add_argument("--address", default=None,
                    help="with --engine ray: a Ray cluster ('auto', HOST:PORT; default: "
                         "RAY_ADDRESS, else a local instance)")
    sp.add_argument("--resume", action="store_true",
                    help="reuse trainings and runs already written with the same settings")
    max_runs_option(sp)
    sp.set_defaults(func=cmd_scenarios)

    sp = sub.add_parser("sensitivity", help="the atlas: every reconstructed parameter x0.8, "
                        "x1.25 against the claims")
    sp.add_argument("--all", action="store_true", help="5.1 and 5.2 too (default: 5.3)")
    sp.add_argument("--seeds", type=seed_list_arg, default=None,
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
    engine_options(sp)
    sp.set_defaults(func=cmd_sensitivity)
