"""The commands that show couriers: video, view."""
from __future__ import annotations

from hdca_mj.cli.common import (UsageError, check_suffix, couriers_of, domain_of,
                                even_size, fail, learned_for, resolve_time_limit,
                                run_options, say, starts_of, video_options, world_of)


def video_events(text: str | None) -> list | None:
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
    check_suffix(args.out, ".mp4", "--out")
    video.check_options(args.fps, args.width, args.height)   # bad sizes fail before training
    domain = domain_of(args)
    agents = couriers_of(args, domain)
    world = world_of(args)
    args.start = starts_of(args, agents, world)
    from hdca_mj.rollout import make_env
    events = video_events(args.events)
    make_env(args.start, len(agents), world=world)   # a bad start fails before any training
    resolve_time_limit(args, domain, world)
    learned = learned_for(args, domain, agents)
    results = video.record(domain, agents, args.start, args.out, learned=learned,
                           time_limit=args.time_limit, fps=args.fps, width=args.width,
                           height=args.height, seed=args.seed, events=events, world=world)
    for r in results:
        rec = r.record
        when = (f"in {rec['completion_time_s']} s" if rec["completion_time_s"] is not None
                else f"at the {args.time_limit:g} s time limit")
        say(f"{rec['agent']}: {rec['status']} {when}, tasks done: "
               f"{' '.join(rec['sequence']) or 'none'}")
    say(f"wrote {args.out}")
    failed = [r.record["agent"] for r in results if r.record["status"] != "completed"]
    if failed:
        return fail("video", f"{len(failed)} courier run(s) did not complete "
                                f"({', '.join(failed)})")
    return 0



def cmd_view(args) -> None:
    from hdca_mj.adapters import view
    from hdca_mj.harness.testing import start_yaw
    from hdca_mj.rollout import make_env
    domain = domain_of(args)
    agents = couriers_of(args, domain)
    world = world_of(args)
    args.start = starts_of(args, agents, world)
    view.check_display()                             # before MuJoCo reaches for the display
    make_env(args.start, len(agents), world=world)   # a bad start fails before any training
    resolve_time_limit(args, domain, world)
    learned = learned_for(args, domain, agents)
    view.launch(domain, agents, args.start, learned, time_limit=args.time_limit,
                start_yaw=start_yaw(args.seed), width=args.width, height=args.height,
                progress=say, world=world)



def register(sub) -> None:
    sp = sub.add_parser("video", help="agents as couriers of one scene, with the activation panel")
    sp.add_argument("--agents", default="AR,ANR,AL", help="comma-separated agent kinds (1-3)")
    sp.add_argument("--start", default=None, help="default: the world's showcase_start")
    sp.add_argument("--starts", nargs="+", default=None, metavar="START",
                    help="one start per agent: intersection names or x,y points")
    sp.add_argument("--out", default="errands.mp4", help="MP4 file to write")
    sp.add_argument("--events", default=None, metavar="EXPERIMENT[.CASE]",
                    help="the world events of an experiment's case, e.g. "
                         "interruptions.payroll_closed (drawn on the map)")
    run_options(sp)
    video_options(sp)
    sp.set_defaults(func=cmd_video)

    sp = sub.add_parser("view", help="interactive viewer with the agents (needs a display)")
    sp.add_argument("--agents", default="AR,ANR,AL", help="comma-separated agent kinds (1-3)")
    sp.add_argument("--start", default=None, help="default: the world's showcase_start")
    sp.add_argument("--starts", nargs="+", default=None, metavar="START",
                    help="one start per agent: intersection names or x,y points")
    run_options(sp)
    sp.add_argument("--width", type=even_size, default=1024)
    sp.add_argument("--height", type=even_size, default=768)
    sp.set_defaults(func=cmd_view)
