"""What the commands share: the one-line usage error, messages, the arguments every
command parses the same way (worlds, domains, starts, learned coefficients, seeds,
time limits, sizes), their option groups and the exit code of a command that runs
experiments."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np


class UsageError(Exception):
    """Input the user must change; printed as one line, exit code 2."""


class Terminated(BaseException):
    """SIGTERM, raised in the main process so that every `finally` and atomic write cleans
    up as for Ctrl-C."""


MAX_VIDEO_SIZE = 3840  # pixels (hdca_mj.outputs.video.MAX_SIZE)


def check_suffix(path: str, suffix: str, option: str) -> Path:
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise UsageError(f"{option} {path!r}: the file name must end in {suffix}")
    return p


def say_claim(c: dict) -> None:
    """One claim's line: its verdict, section, text, our figure and the paper's."""
    mark = {True: "holds", False: "DOES NOT HOLD", None: "reported"}[c["holds"]]
    say(f"  [{mark}] {c['section']} {c['claim']}: ours {c['ours']} (paper {c['paper']})")


def say(msg: str) -> None:
    print(msg, flush=True)


def domain_of(args):
    from hdca_mj.agent.domain import load_domain
    from hdca_mj.harness.spec import domain_file
    return load_domain(domain_file(args.domain))


def world_of(args):
    """--world as the resolved manifest path (None: the office); bad: a one-line error."""
    from hdca_mj.suite.world import load_world
    return str(load_world(getattr(args, "world", None)).manifest)


def start_of(args, which: str = "default_start"):
    """--start, or the world's default (or showcase) start. `random` is drawn here, from
    --seed (a free hallway point, as the suite draws one), and returned as that point, so
    that the record holds the start that ran and the same seed gives the same start."""
    if args.start == "random":
        from hdca_mj import suite
        env = suite.load("courier", "errands", task_kwargs={
            "start": "random", "world": world_of(args),
            "random": int(getattr(args, "seed", 0) or 0)})
        env.reset()
        x, y = env.task.start_point
        say(f"random start from seed {getattr(args, 'seed', 0)}: ({x:.4f}, {y:.4f})")
        return (x, y)
    if args.start is not None:
        return args.start
    from hdca_mj.suite.world import load_world
    return getattr(load_world(args.world), which)


def starts_of(args, agents, world):
    """The couriers' starts of video and view: --starts (one per agent, each checked), or
    --start (or the world's showcase start) for all, placed apart near it (said so)."""
    if not getattr(args, "starts", None):
        start = start_of(args, "showcase_start")
        if len(agents) > 1:
            say(f"{len(agents)} couriers from one start: placed apart near it (0.8 m "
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


def learned_of(args, domain):
    """--coefficients, validated (a file whose coefficients no longer match its content_hash
    is refused); one without a content_hash (written before files carried one, or by hand)
    is used as it is, with one line saying so."""
    from hdca_mj.agent.learning import load_learned
    if not args.coefficients:
        return None
    learned = load_learned(args.coefficients, domain)
    if learned.get("content_hash") is None:
        say(f"note: {args.coefficients} has no content_hash (written before coefficients "
               "files carried one, or by hand): its coefficients are used unchecked")
    return learned


def learned_for(args, domain, kinds):
    """Per agent its learned coefficients: --coefficients, or trained first (one line).
    Coefficients given for kinds none of which learns would be ignored: a usage error."""
    learned = learned_of(args, domain)        # the file validated first
    if getattr(args, "coefficients", None) and not any(domain.agent(k).learning for k in kinds):
        learners = ", ".join(n for n, a in domain.agents.items() if a.learning)
        raise UsageError(f"--coefficients {args.coefficients}: {', '.join(kinds)} "
                         f"{'does' if len(kinds) == 1 else 'do'} not learn, so the "
                         f"coefficients would be ignored; valid choices are a kind that "
                         f"learns ({learners})")
    from hdca_mj.harness.training import learned_per_agent
    return learned_per_agent(domain, kinds, learned, say, getattr(args, "train", None))


def fail(command: str, what: str) -> int:
    """Exit code 1 with the one last line on stderr that says what failed (the outputs are
    written)."""
    print(f"hdca {command}: failed: {what}", file=sys.stderr)
    return 1


def exit_code(results: list[dict], what: str) -> int:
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
    return fail(what, "; ".join(parts))



def provenance_of(results: list[dict]) -> dict:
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



def cpu_seconds() -> float:
    """CPU time of this process and its finished children (the worker pool)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def couriers_of(args, domain) -> list[str]:
    """--agents as one to three agent kinds of the domain (one per courier)."""
    agents = [a.strip() for a in args.agents.split(",") if a.strip()]
    if not 1 <= len(agents) <= 3:
        raise UsageError(f"--agents {args.agents!r}: one to three agent kinds, e.g. AR,ANR,AL")
    for a in agents:
        domain.agent(a)
    return agents



def whole_number(minimum: int):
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


positive_int = whole_number(1)
non_negative_int = whole_number(0)


def seed_arg(text: str) -> int:
    """A whole number >= 0 (a seed)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: a whole number >= 0")
    return value


def seed_list_arg(text: str) -> tuple[int, ...]:
    """A comma-separated list of distinct whole numbers >= 0."""
    try:
        seeds = tuple(int(t) for t in text.split(","))
    except ValueError:
        seeds = ()
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(
            f"{text!r}: distinct whole numbers >= 0, comma-separated (e.g. 0 or 0,1,2)")
    return seeds


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: a number > 0") from None
    if not np.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: a number > 0")
    return v


def time_limit_arg(text: str) -> "float | str":
    """--time-limit: seconds > 0, or auto (from the world: hdca_mj.time_limit)."""
    if text == "auto":
        return text
    try:
        return positive_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text!r}: a number of seconds > 0 or auto") from None


def resolve_time_limit(args, domain, world) -> None:
    """`--time-limit auto` resolved to seconds from the world (printed), in place."""
    from hdca_mj import time_limit
    try:
        args.time_limit, line = time_limit.resolve(args.time_limit, domain, world, args.start)
    except time_limit.TimeLimitError as e:
        raise UsageError(str(e)) from None
    if line:
        say(line)


def even_size(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v % 2 or not 64 <= v <= MAX_VIDEO_SIZE:
        raise argparse.ArgumentTypeError(f"{text!r}: an even number of pixels, "
                                         f"64..{MAX_VIDEO_SIZE}")
    return v



# Option groups of several commands.


def video_options(sp, default_width=640, default_height=480):
    sp.add_argument("--fps", type=positive_int, default=20, help="frames per second")
    sp.add_argument("--width", type=even_size, default=default_width, help="pixels")
    sp.add_argument("--height", type=even_size, default=default_height, help="pixels")

def world_options(sp):
    sp.add_argument("--world", default=None,
                    help="world: office, clinic, a NAME.world.toml or NAME.xml (default: "
                         "the experiment file's, else office)")
    sp.add_argument("--domain", default=None,
                    help="domain: a name in tasks/ or a .toml file (default: the "
                         "experiment file's, else tasks/office_errands.toml)")

def run_options(sp):
    world_options(sp)
    sp.add_argument("--coefficients", default=None,
                    help="learned coefficients (JSON written by training)")
    sp.add_argument("--train", default=None, metavar="EXPERIMENT",
                    help="without --coefficients, train a learner with this experiment "
                         "(a name or file; default: the experiment that defines it)")
    sp.add_argument("--time-limit", type=time_limit_arg, default=150.0,
                    help="seconds, or auto: from the route through the errands "
                         "(assets/time_limit.toml)")
    sp.add_argument("--seed", type=seed_arg, default=0,
                    help="start heading: 0 faces east, others draw one from the seed")


def engine_options(sp) -> None:
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--address", default=None,
                    help="a Ray cluster to attach to ('auto', HOST:PORT; default: RAY_ADDRESS, "
                         "else a local Ray instance)")
    sp.add_argument("--workers", type=positive_int, default=2,
                    help="CPUs of the local Ray instance (ignored on a cluster)")
    sp.add_argument("--resume", action="store_true",
                    help="skip points already written with the same configuration")
    sp.add_argument("--serial", action="store_true",
                    help="run every task in this process, without Ray (same results)")


def max_runs_option(sp) -> None:
    from hdca_mj.util.limits import DEFAULT_MAX_RUNS
    sp.add_argument("--max-runs", type=positive_int, default=None, metavar="N",
                    help="start at most N runs: a larger request is refused before any work "
                         f"(default: {DEFAULT_MAX_RUNS:,}; the command says how many runs it "
                         "is about to start and about how long they take)")
