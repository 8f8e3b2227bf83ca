"""Bad input and faults, as a table: one row per failure mode.

A row is the input (the `hdca` arguments and the files to write first, as edits of the
shipped domain file or of a tiny experiment), the expected exit code, the words the one-line
message must contain, and the files that must not exist afterwards. A new failure mode is
one more `Case(...)` line. Most rows fail during validation, before any run; rows that need
a run use a tiny experiment (one start, one seed, a few seconds of simulated time).

Modes: "inline" runs `cli.main` in this process; "process" runs the installed script (for
the worker pool and hangs, with a timeout); "sigint"/"sigterm" start the script, wait for a
line of its output, then send the signal.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hdca_mj import cli
from hdca_mj.harness import experiments
from hdca_mj.agent.domain import default_domain_path

DOMAIN = default_domain_path().read_text()


def _valid_coefficients() -> str:
    """A well-formed coefficients file (the domain's own coefficients as BI's)."""
    import json
    from hdca_mj.agent.domain import load_domain
    from hdca_mj.agent.learning import learned_dict
    d = load_domain()
    return json.dumps(learned_dict(d, d.coefficients, ["bi"], {"runs": []}))

def _edited_coefficients(drop_hash: bool = False) -> str:
    """The valid coefficients file with one sigma link changed by hand (its config_hash and
    content_hash left as they were), or, with `drop_hash`, unchanged but without the
    content_hash (a file written before files carried one)."""
    import json
    data = json.loads(_valid_coefficients())
    if drop_hash:
        del data["content_hash"]
    else:
        data["sigma"][0][1] = -0.02
    return json.dumps(data)


TINY = """
[experiment]
section = "5.2"
method = "bi"
description = "one start, one seed, a few seconds: for fault tests"
learner = "ABI"
agents = ["ABI", "ANBI"]

[training]
start = [0.0, 4.0]
max_runs = 1

[testing]
starts = ["I12"]
seeds = [0]
time_limit = 3.0
"""
# (TINY's test runs time out: an experiment on it exits 1, its outputs written.)
TINY_HEBBIAN = """
[experiment]
method = "hebbian"
learner = "AH"
agents = ["AH", "ANH"]

[training]
start = [0.0, 4.0]
route = [[0.0, 6.0]]

[testing]
starts = [[0.0, 4.0]]
time_limit = 3.0
"""
# A team experiment (hdca_mj.harness.team), for its bad-input rows (all fail on validation).
TEAM = """
[team]
agents = ["AR"]
sizes = [1, 2]
start_sets = 1
time_limit = 3.0

[[claims]]
id = "none"
claim = "no errand twice"
predicate = "no_task_twice"
agent = "AR"
size = 2
at_least = 1.0
"""
# A longer experiment, for signals to arrive while workers run.
SLOW = TINY.replace('starts = ["I12"]', 'starts = "intersections"').replace(
    "time_limit = 3.0", "time_limit = 40.0")


def edit(base: str, *pairs: tuple[str, str]) -> str:
    """`base` with each (old, new) replaced; old must occur exactly once."""
    for old, new in pairs:
        assert base.count(old) == 1, old
        base = base.replace(old, new)
    return base


def dom(*pairs) -> dict:
    """Files: d.toml = the domain file with edits."""
    return {"d.toml": edit(DOMAIN, *pairs)}


def exp(*pairs, base=TINY) -> dict:
    """Files: e.toml = the tiny experiment with edits."""
    return {"e.toml": edit(base, *pairs)}


def world(*pairs, xml: tuple = ()) -> dict:
    """Files: w.world.toml and w.xml, copies of the office's manifest and MJCF with edits."""
    from hdca_mj.suite.world import load_world
    office = load_world("office")
    manifest = edit(office.manifest.read_text(), ('mjcf = "office.xml"', 'mjcf = "w.xml"'),
                    *pairs)
    return {"w.world.toml": manifest, "w.xml": edit(office.mjcf.read_text(), *xml)}


SCEN = """
[scenarios]
profiles = 2
realizations = 1
starts = 1
[profile]
half_width = { value = 1.0, unit = "activation", why = "t" }
resolution = { value = 0.01, unit = "activation", why = "t" }
[worlds.w]
world = "office"
[[claims]]
id = "c"
claim = "c"
all = [{ agent = "ANR", predicate = "mean_ratio", other = "AR", min = 1.0 }]
"""
SCEN_S = ["scenarios", "s.toml", "--out", "o", "--workers", "1"]


def scen(*pairs) -> dict:
    """Files: s.toml = a small scenario file with edits."""
    return {"s.toml": edit(SCEN, *pairs)}


RUN_D = ["run", "--agent", "AR", "--start", "I12", "--domain", "d.toml", "--out", "o",
         "--time-limit", "2"]
EXP_E = ["experiment", "e.toml", "--out", "o", "--workers", "1"]   # no pool to start
SPEED = 'speed = { value = 1.0,'


@dataclasses.dataclass
class Case:
    id: str
    argv: list
    files: dict = dataclasses.field(default_factory=dict)
    code: int = 2
    words: tuple = ()
    absent: tuple = ("o",)
    mode: str = "inline"
    before: list | None = None    # a command run first (must exit 0), then `after` written
    after: dict = dataclasses.field(default_factory=dict)
    remove: tuple = ()            # files deleted after `before`
    wait_for: str = "line"        # signal modes: the first output line, or a "temp" file
    group: bool = True            # signal modes: to the process group (as Ctrl-C), or the pid


CASES = [
    # ---- typos: unknown keys name the key and the valid ones
    Case("redundancy typo", RUN_D, dom(("sets = [{ name", "set = [{ name")),
         words=("d.toml", "redundancy.set", "valid choices are pairs, sets")),
    Case("the same start by name and by coordinates", EXP_E,
         exp(('starts = ["I12"]', 'starts = ["I12", [12.0, 12.0]]')),
         words=("e.toml", "testing.starts", "[12.0, 12.0] appears twice", "as 'I12'")),
    Case("coefficients for a kind that does not learn", ["run", "--agent", "ANR", "--out", "o",
                                                        "--coefficients", "c.json"],
         {"c.json": _valid_coefficients()}, words=("--coefficients", "ANR does not learn", "AL")),
    Case("coefficients changed after training", ["run", "--agent", "ABI", "--out", "o",
                                                  "--coefficients", "c.json"],
         {"c.json": _edited_coefficients()},
         words=("c.json", "content_hash", "no longer match the hash written with them",
                "hdca train")),
    Case("coefficients without a content_hash: used, and said so",
         ["run", "--agent", "ABI", "--start", "I12", "--time-limit", "1", "--out", "o",
          "--coefficients", "c.json"], {"c.json": _edited_coefficients(drop_hash=True)},
         code=1, words=("note: c.json has no content_hash", "used unchecked"), absent=()),
    Case("MUJOCO_GL that does not exist", ["run", "--agent", "AR", "--out", "o"],
         mode="process_bogus_gl", words=("MUJOCO_GL=bogus", "valid choices are egl")),
    Case("--train with an experiment of another learner", ["run", "--agent", "AL", "--out", "o",
                                                          "--train", "bi"],
         words=("--train bi", "its learner is ABI, not AL")),
    Case("train into a folder that is a file: refused before training",
         ["train", "e.toml", "--out", "f/c.json"], {**exp(), "f": "a file"},
         words=("cannot write f/c.json", "f is a file, not a folder"), absent=()),
    Case("run into a folder under a file: refused before the run",
         ["run", "--agent", "AR", "--out", "f/o"], {"f": "a file"},
         words=("cannot write f/o", "f is a file, not a folder"), absent=()),
    Case("a negative stress seed", ["stress", "--seed", "-1", "--out", "o"],
         words=("--seed", "'-1'", "a whole number >= 0")),
    Case("experiment seed typo", EXP_E, exp(("seeds = [0]", "seed = [5]")),
         words=("e.toml", "testing.seed", "seeds", "time_limit")),
    Case("experiment max_rnus", EXP_E, exp(("max_runs = 1", "max_rnus = 1")),
         words=("training.max_rnus", "max_runs")),
    Case("unknown table", EXP_E, exp(("[testing]", "[tests]")),
         words=("tests", "experiment, training, testing, domain")),
    Case("traffic switch not 0 or 1", RUN_D,
         dom(("deadlock_span = { value = 1,", "deadlock_span = { value = 2,")),
         words=("d.toml", "deadlock_span", "valid choices are 0, 1")),
    Case("rest-pass side not 0 or 1", RUN_D,
         dom(("rest_pass_side = { value = 1,", "rest_pass_side = { value = 3,")),
         words=("d.toml", "rest_pass_side", "valid choices are 0, 1")),
    Case("negative escape_free", RUN_D,
         dom(("escape_free = { value = 0.3,", "escape_free = { value = -0.3,")),
         words=("d.toml", "escape_free", "must be >= 0")),
    Case("negative rest_pass_aside", RUN_D,
         dom(("rest_pass_aside = { value = 0.5,", "rest_pass_aside = { value = -0.5,")),
         words=("d.toml", "rest_pass_aside", "must be >= 0")),
    Case("negative receding_reach", RUN_D,
         dom(("receding_reach = { value = 1.0,", "receding_reach = { value = -1.0,")),
         words=("d.toml", "receding_reach", "must be >= 0")),
    Case("overlap-bearing switch not 0 or 1", RUN_D,
         dom(("overlap_bearing = { value = 0,", "overlap_bearing = { value = 2,")),
         words=("d.toml", "overlap_bearing", "valid choices are 0, 1")),
    Case("covered-waypoint switch not 0 or 1", RUN_D,
         dom(("pass_covered_waypoint = { value = 1,", "pass_covered_waypoint = { value = 5,")),
         words=("d.toml", "pass_covered_waypoint", "valid choices are 0, 1")),
    Case("negative park clearance", RUN_D,
         dom(("park_clearance = { value = 0.3,", "park_clearance = { value = -0.3,")),
         words=("d.toml", "park_clearance", "must be >= 0")),
    Case("domain extra key", RUN_D, dom(('[domain]\n', '[domain]\ntitle = "x"\n')),
         words=("domain.title", "name, description")),
    Case("desires extra key", RUN_D, dom(("[desires]\n", "[desires]\ncolour = 1\n")),
         words=("desires.colour", "names")),
    Case("initial.beliefs", RUN_D, dom(("[initial.desires]", "[initial.beliefs]\nx = 1\n"
                                        "[initial.desires]")),
         words=("initial.beliefs", "intentions, desires")),
    Case("rows not a table", RUN_D, dom(("rows = { getPens = 0.15 }", "rows = 5")),
         words=("coefficients.belief_bar_desire.rows", "5")),
    Case("redundancy.pairs a number", RUN_D,
         dom(('sets = [{ name = "pens", tasks = ["GetPensFromSC", "GetPensFromAO"] }]', "pairs = 5")),
         words=("redundancy.pairs", "5")),
    Case("a duplicate geom name in a world's MJCF", ["run", "--agent", "AR", "--world",
                                                      "w.world.toml", "--out", "o"],
         world(xml=[('name="block_01"', 'name="block_00"')]),
         words=("w.xml: line 61", "repeated name 'block_00'", "MuJoCo")),
    # ---- limits announced before work
    Case("a stress of 10^9 cases", ["stress", "--cases", "1000000000", "--out", "o"],
         words=("1,000,000,000 navigation cases", "days of CPU time",
                "over the limit of 20,000 runs", "--max-runs 1000000100")),
    Case("a stress over its --max-runs", ["stress", "--cases", "10", "--errand-cases", "0",
                                          "--max-runs", "5", "--out", "o"],
         words=("10 runs", "over --max-runs 5", "--max-runs 10")),
    Case("a sweep of 10^6 grid points", ["sweep", "big.toml", "--out", "o", "--serial"],
         {"big.toml": '[sweep]\nexperiments = ["bi"]\n[parameters]\n'
          '"learning.gamma" = { relative = { from = 0.5, to = 1.5, steps = 1000 } }\n'
          '"initial.intentions.GetPensFromSC" = { relative = { from = 0.5, to = 1.5, '
          'steps = 1000 } }\n'},
         words=("big.toml", "1,000,000 points (1000 x 1000)", "136,000,000 runs",
                "over the limit of 20,000 runs", "--max-runs 136000000")),
    Case("a scenario file over its --max-runs", SCEN_S + ["--max-runs", "5"], scen(),
         words=("2 scenarios", "86 runs", "over --max-runs 5", "--max-runs 86")),
    # ---- scenario files (hdca scenarios), before any run
    Case("a scenario file's typo", SCEN_S, scen(("profiles = 2", "profils = 2")),
         words=("s.toml", "scenarios.profils", "profiles")),
    Case("a scenario world both named and generated", SCEN_S,
         scen(('world = "office"', 'world = "office"\ngenerate = { rows = 3, cols = 3 }')),
         words=("s.toml", "worlds.w", "either world", "or generate")),
    Case("a scenario claim of an agent the base has not", SCEN_S,
         scen(('agent = "ANR"', 'agent = "ABI"')),
         words=("s.toml", "claims[0].all[0].agent", "'ABI'", "valid choices are AR, ANR, AL")),
    Case("random targets on a grid of 4 segments", SCEN_S,
         scen(('world = "office"', 'generate = { rows = 2, cols = 2, random_targets = true }')),
         words=("s.toml", "worlds.w.generate", "random targets need at least 5")),
    Case("a scenario profile's unit", SCEN_S,
         scen(('half_width = { value = 1.0, unit = "activation"',
               'half_width = { value = 1.0, unit = "s"')),
         words=("s.toml", "profile.half_width.unit", "'activation'")),
    Case("more test starts than the world has", SCEN_S, scen(("starts = 1", "starts = 16")),
         words=("s.toml", "scenarios.starts", "16", "15 intersections besides")),
    Case("an engine that does not exist", SCEN_S + ["--engine", "spark"], scen(),
         words=("--engine", "spark", "local", "ray")),
    # ---- nonsense values, before any run
    Case("repeller_range 0", RUN_D, dom(("repeller_range = { value = 0.6,",
                                         "repeller_range = { value = 0,")),
         words=("navigation.repeller_range", "> 0")),
    Case("heading_substeps 0", RUN_D, dom(("heading_substeps = { value = 4,",
                                           "heading_substeps = { value = 0,")),
         words=("navigation.heading_substeps", "whole number")),
    Case("heading_substeps 2.5", RUN_D, dom(("heading_substeps = { value = 4,",
                                             "heading_substeps = { value = 2.5,")),
         words=("navigation.heading_substeps", "2.5")),
    Case("tie_margin -2", RUN_D, dom(("tie_margin = { value = 2.0,",
                                      "tie_margin = { value = -2,")),
         words=("deliberation.tie_margin", ">= 0")),
    Case("unreachable speed", RUN_D, dom((SPEED, 'speed = { value = 100.0,')),
         words=("navigation.speed", "wheels", "m/s")),
    Case("unreachable speed, experiment", EXP_E,
         exp(("time_limit = 3.0", "time_limit = 3.0\n[domain.navigation]\nspeed = 100.0")),
         words=("e.toml", "navigation.speed", "wheels")),
    # ---- stability of the Euler step
    Case("desire_self -30", RUN_D, dom(("[coefficients.desire_self]\nvalue = -0.5",
                                      "[coefficients.desire_self]\nvalue = -30")),
         words=("coefficients.desire_self", "forward Euler", "-10")),
    Case("intention_self -25", RUN_D, dom(("[coefficients.intention_self]\nvalue = -0.02",
                                         "[coefficients.intention_self]\nvalue = -25")),
         words=("coefficients.intention_self", "forward Euler")),
    Case("an intention-to-desire link of -500", RUN_D,
         dom(('"I.MailLetter" = { value = 0.01,', '"I.MailLetter" = { value = -500,')),
         words=("d.toml", "the link I.MailLetter -> D.mailLetter",
                'links."D.mailLetter"."I.MailLetter" = -500 /s', "in mode MailLetter",
                "without this link the step is stable")),
    Case("an intention-to-intention link of -20000", RUN_D,
         dom(('[links."D.mailLetter"]', '[links."I.MailLetter"]\n"I.RetrieveCheck" = '
              '{ value = -20000, unit = "1/s", why = "x" }\n\n[links."D.mailLetter"]')),
         words=("d.toml", "the link I.RetrieveCheck -> I.MailLetter",
                'links."I.MailLetter"."I.RetrieveCheck" = -20000 /s')),
    # ---- world events (experiment files, `hdca video --events`)
    Case("event type typo", EXP_E, {"e.toml": TINY + '[[events]]\ntype = "door"\n'},
         words=("e.toml", "events[0].type", "'door'", "hallway_blocked, target_closed")),
    Case("blocked hallway not neighbours", EXP_E,
         {"e.toml": TINY + '[[events]]\ntype = "hallway_blocked"\nhallway = ["I12", "I23"]\n'},
         words=("e.toml", "events[0].hallway", "not neighbours")),
    Case("case without events", EXP_E, {"e.toml": TINY + '[cases.x]\ndescription = "a"\n'},
         words=("e.toml", "cases.x.events", "missing")),
    # ---- requests over time (world events of type requests)
    Case("requests at an unknown target", EXP_E,
         {"e.toml": TINY + '[[events]]\ntype = "requests"\ntarget = "kitchen"\nat = [5.0]\n'},
         words=("e.toml", "events[0].target", "'kitchen'", "mail_room, payroll")),
    Case("requests: a rate with no count or until", EXP_E,
         {"e.toml": TINY + '[[events]]\ntype = "requests"\ntarget = "payroll"\nrate = 0.1\n'},
         words=("e.toml", "events[0]", "needs count (arrivals) or until")),
    Case("requests: a negative arrival time", EXP_E,
         {"e.toml": TINY + '[[events]]\ntype = "requests"\ntarget = "payroll"\nat = [-2.0]\n'},
         words=("e.toml", "events[0].at[0]", "valid range is a time >= 0 s")),
    Case("requests without the domain's [requests] section", EXP_E,
         {"e.toml": TINY.replace("learner", 'domain = "d.toml"\nlearner', 1)
          + '[[events]]\ntype = "requests"\ntarget = "payroll"\nat = [1.0]\n',
          "d.toml": DOMAIN.replace("[requests]\nintention", "# [requests]\n# intention")},
         words=("e.toml", "events", "the domain's [requests] section")),
    Case("video events: no such case", ["video", "--agents", "AR", "--out", "v.mp4",
                                        "--events", "interruptions.nope"],
         words=("--events", "interruptions.hallway_blocked"), absent=("v.mp4",)),
    # ---- experiment files: empty, duplicated, outside the hallways
    Case("testing.starts empty", EXP_E, exp(('starts = ["I12"]', "starts = []")),
         words=("testing.starts", "at least one start")),
    Case("agents empty", EXP_E, exp(('agents = ["ABI", "ANBI"]', "agents = []")),
         words=("experiment.agents", "at least one entry is needed")),
    Case("duplicate starts", EXP_E, exp(('starts = ["I12"]', 'starts = ["I12", "I12"]')),
         words=("testing.starts", "twice")),
    Case("duplicate seeds", EXP_E, exp(("seeds = [0]", "seeds = [0, 0]")),
         words=("testing.seeds", "each seed once")),
    Case("negative seed", EXP_E, exp(("seeds = [0]", "seeds = [-1]")),
         words=("testing.seeds[0]", "-1", "greater than or equal to 0")),
    Case("test start in a block", EXP_E, exp(('starts = ["I12"]', "starts = [[3.0, 3.0]]")),
         words=("testing.starts[0]", "not in a hallway")),
    Case("a start too close to a wall", ["run", "--agent", "AR", "--start", "0.9,9",
                                          "--out", "o"],
         words=("start (0.9, 9.0)", "too close to a wall", "0.100 m from the nearest wall",
                "footprint needs 0.210 m", "valid choices are I00..I33")),
    Case("a test start too close to a wall", EXP_E,
         exp(('starts = ["I12"]', "starts = [[0.9, 9.0]]")),
         words=("e.toml", "testing.starts[0]", "too close to a wall", "0.210 m")),
    Case("route point in a block", EXP_E,
         exp(("route = [[0.0, 6.0]]", "route = [[3.0, 9.0]]"), base=TINY_HEBBIAN),
         words=("training.route[0]", "not in a hallway")),
    Case("training start in a block", EXP_E, exp(("start = [0.0, 4.0]", "start = [3.0, 3.0]")),
         words=("training.start", "not in a hallway")),
    Case("max_runs 0", EXP_E, exp(("max_runs = 1", "max_runs = 0")),
         words=("training.max_runs", "greater than or equal to 1")),
    Case("time_limit inf", EXP_E, exp(("time_limit = 3.0", "time_limit = inf")),
         words=("testing.time_limit", "finite")),
    # ---- command-line options
    Case("train --out png", ["train", "e.toml", "--out", "al.png"], exp(),
         words=("--out", "al.png", ".json"), absent=("al.png", "al.json")),
    Case("video too large", ["run", "--agent", "AR", "--out", "o", "--video", "v.mp4",
                             "--width", "20000", "--height", "20000"],
         words=("--width", "20000", "3840"), absent=("o", "v.mp4")),
    Case("video not mp4", ["run", "--agent", "AR", "--out", "o", "--video", "v.avi"],
         words=("--video", ".mp4"), absent=("o", "v.avi")),
    Case("width below height", ["reproduce", "--out", "o", "--width", "320",
                                "--height", "480"], words=("320x480", "width")),
    Case("video start in a wall", ["reproduce", "--out", "o", "--video-start", "3,3"],
         words=("--video-start", "hallway")),
    Case("coefficients with an unknown key", ["run", "--agent", "AR", "--out", "o",
                                              "--coefficients", "c.json"],
         {"c.json": '{"format": "hdca-learned-coefficients/1", "tasks": [], "colour": 1}'},
         words=("c.json", "colour", "valid choices are format")),
    # ---- runs that end in a fault, still one line
    Case("HBI training run times out", ["train", "e.toml", "--out", "c.json"],
         exp(('method = "bi"', 'method = "hbi"'), ('learner = "ABI"', 'learner = "AL"'),
             ('agents = ["ABI", "ANBI"]', 'agents = ["AL"]'), ("max_runs = 1", "max_runs = 2"),
             ("time_limit = 3.0", "time_limit = 1.0")),
         code=0, words=("wrote", "c.json"), absent=()),
    Case("a run file in the way (folder), 2 workers", EXP_E + ["--workers", "2"],
         {**exp(), "o/e.runs/ABI__I12__seed0.json/x": ""}, mode="process",
         words=("cannot write", "ABI__I12__seed0.json"), absent=("o/e.json",)),
    Case("a coefficients file in the way (folder)", EXP_E,
         {**exp(), "o/e.coefficients.json/x": ""},
         words=("cannot write", "e.coefficients.json"), absent=("o/e.json", "o/e.runs")),
    # ---- resume: only matching runs are reused
    Case("resume after a changed time limit", EXP_E + ["--resume"], exp(), code=1,
         before=EXP_E, after=exp(("time_limit = 3.0", "time_limit = 2.0")),
         words=("training in", "discarded", "0 reused, 2 discarded"), absent=()),
    Case("resume with unchanged settings", EXP_E + ["--resume"], exp(), code=1,
         before=EXP_E, words=("training reused", "0 test runs (2 reused, 0 discarded"),
         absent=()),
    Case("resume after deleting a run's path file", EXP_E + ["--resume"], exp(), code=1,
         before=EXP_E, remove=("o/e.runs/ABI__I12__seed0.path.json",),
         words=("1 test runs (1 reused, 1 discarded",), absent=()),
    Case("a second configuration into one folder, without --resume", EXP_E, exp(), code=1,
         before=EXP_E, after=exp(("time_limit = 3.0", "time_limit = 2.0")),
         words=("e: replacing the results already in o (e.json, e.coefficients.json, e.runs, "
                "made with other settings)",), absent=()),
    Case("resumed run file without status", EXP_E + ["--resume"], exp(), code=1,
         before=EXP_E, after={"o/e.runs/ABI__I12__seed0.json": '{"agent": "ABI"}'},
         words=("1 test runs (1 reused, 1 discarded",), absent=()),
    # ---- team errands (tasks/*.toml [team], experiments/team_*.toml)
    Case("team communication not 0 or 1", RUN_D,
         dom(('communication = { value = 1, unit = "1"', 'communication = { value = 2, unit = "1"')),
         words=("d.toml", "team.communication", "valid choices are 0 (off), 1 (on)")),
    Case("team claim that excites", RUN_D,
         dom(('claimed_intention = { value = -0.2', 'claimed_intention = { value = 0.1')),
         words=("d.toml", "team.claimed_intention", "must be <= 0")),
    Case("team range neither metres nor always", RUN_D,
         dom(('communication_range = { value = "always"', 'communication_range = { value = -3')),
         words=("d.toml", "team.communication_range", "a range in m > 0, or \"always\"")),
    Case("team experiment with an unknown agent", EXP_E, {"e.toml": TEAM.replace('"AR"', '"AX"')},
         words=("e.toml", "team.agents[0]", "'AX'", "valid choices are")),
    Case("team experiment with an unknown predicate", EXP_E,
         {"e.toml": TEAM.replace('"no_task_twice"', '"fastest"')},
         words=("e.toml", "claims[0].predicate", "no_task_twice")),
    Case("team experiment with a request at no target", EXP_E,
         {"e.toml": TEAM + '[[events]]\ntype = "requests"\ntarget = "moon"\nat = [1.0]\n'},
         words=("e.toml", "events[0].target", "'moon'", "valid choices are")),
    Case("team experiment with a wait claim but no requests", EXP_E,
         {"e.toml": TEAM.replace('"no_task_twice"', '"mean_wait"')},
         words=("e.toml", "claims[0].predicate", "mean_wait needs requests")),
    Case("team experiment with --world", EXP_E + ["--world", "clinic"], {"e.toml": TEAM},
         words=("e.toml", "takes --out and --workers only")),
    # ---- signals: one line, 130/143, no temp files, no worker tracebacks
    Case("SIGINT with 2 workers", EXP_E + ["--workers", "2"], exp(base=SLOW), code=130,
         mode="sigint", words=("interrupted",), absent=("o/e.json",)),
    Case("SIGTERM with 2 workers", EXP_E + ["--workers", "2"], exp(base=SLOW), code=143,
         mode="sigterm", words=("terminated",), absent=("o/e.json",)),
    Case("SIGTERM to the main process only", EXP_E + ["--workers", "2"], exp(base=SLOW),
         code=143, mode="sigterm", words=("terminated",), absent=("o/e.json",), group=False),
    Case("SIGTERM while writing a video", ["video", "--agents", "AR", "--out", "v.mp4",
                                           "--time-limit", "60"], code=143, mode="sigterm",
         words=("terminated",), absent=("v.mp4",), wait_for="temp"),
    Case("SIGINT while writing a video", ["video", "--agents", "AR", "--out", "v.mp4",
                                          "--time-limit", "60"], code=130, mode="sigint",
         words=("interrupted",), absent=("v.mp4",), wait_for="temp"),
]


def _script() -> str:
    return str(Path(sys.executable).with_name("hdca"))


def _temp_files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*"))


_WARM = []


def _warm_compiled_kernels() -> None:
    """Compiles (and caches) the suite's kernels once, in a process of its own: a signal
    that lands while numba writes its cache is swallowed by numba's ctypes callback, which
    prints a traceback of its own; the signal tests measure the command, not a cold cache."""
    if not _WARM:
        subprocess.run([sys.executable, "-c", "from hdca_mj import rollout\n"
                        "from hdca_mj.agent.domain import load_domain\n"
                        "rollout.run_errands(load_domain(), 'AR', 'I12', time_limit=1.0)"],
                       check=True, timeout=300)
        _WARM.append(True)


def _signal_run(case: Case, cwd: Path) -> tuple[int, str, str]:
    _warm_compiled_kernels()
    proc = subprocess.Popen([_script(), *case.argv], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        if case.wait_for == "temp":                 # e.g. the video's .tmp.mp4
            deadline = time.monotonic() + 30
            while not _temp_files(cwd) and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(0.5)
        else:
            proc.stdout.readline()                  # the command is under way
            time.sleep(2.0)                         # ... and its workers too
        sig = signal.SIGINT if case.mode == "sigint" else signal.SIGTERM
        if case.group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    return proc.returncode, out, err


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow)
                                  if c.mode != "inline" or c.before or "training" in c.id or "in the way" in c.id
                                  else c for c in CASES],
                         ids=[c.id for c in CASES])
def test_bad_input(case: Case, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)

    def write(files):
        for name, text in files.items():
            p = tmp_path / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text)

    write(case.files)
    if case.before:
        assert cli.main(case.before) == 1          # TINY's 3 s runs time out: exit 1
        capsys.readouterr()
        write(case.after)
        for name in case.remove:
            (tmp_path / name).unlink()
    if case.mode == "inline":
        code = cli.main(case.argv)
        out, err = capsys.readouterr()
    elif case.mode in ("process", "process_bogus_gl"):
        env = {**os.environ, "MUJOCO_GL": "bogus"} if case.mode == "process_bogus_gl" else None
        proc = subprocess.run([_script(), *case.argv], cwd=tmp_path, capture_output=True,
                              text=True, timeout=300, env=env)  # a loaded machine: minutes
        code, out, err = proc.returncode, proc.stdout, proc.stderr
    else:
        code, out, err = _signal_run(case, tmp_path)
    assert code == case.code, (out, err)
    assert "Traceback" not in err, err
    if case.code == 1:         # a run or claim failed: outputs written, one last line says so
        lines = err.strip().splitlines()
        assert len(lines) == 1 and " failed: " in lines[0], err
        message = out + err
    elif case.code != 0:
        lines = err.strip().splitlines()
        assert len(lines) == 1, err
        message = lines[0]
    else:
        message = out
    for w in case.words:
        assert w in message, (w, message)
    for name in case.absent:
        assert not (tmp_path / name).exists(), name
    assert _temp_files(tmp_path) == []


# ---------------------------------------------------------------------- the Python API
def _nan_action():
    from hdca_mj import suite
    env = suite.load("courier", "errands", task_kwargs={"start": "I12"})
    env.reset()
    env.step(np.array([math.nan, 1.0, 0.0]))


def _environment_kwarg(key):
    def load():
        from hdca_mj import suite
        suite.load("courier", "errands", environment_kwargs={key: 0.05})
    return load


API_CASES = [
    ("NaN controls through the suite", _nan_action, ValueError, ("action", "finite")),
    ("control_timestep in environment_kwargs", _environment_kwarg("control_timestep"),
     ValueError, ("environment_kwargs 'control_timestep'", "task_kwargs",
                  "valid keys are flat_observation")),
    ("an unknown environment kwarg", _environment_kwarg("colour"), ValueError,
     ("environment_kwargs 'colour'", "valid keys are flat_observation")),
]


@pytest.mark.parametrize("fn, error, words", [c[1:] for c in API_CASES],
                         ids=[c[0] for c in API_CASES])
def test_bad_api_input(fn, error, words):
    with pytest.raises(error) as e:
        fn()
    message = str(e.value)
    assert "\n" not in message
    for w in words:
        assert w in message, (w, message)


def test_workers_are_capped_at_runs_and_cpus():
    assert experiments.worker_count(1000, 6) <= min(6, os.cpu_count() or 1)
    assert experiments.worker_count(1000, 6) >= 1
    assert experiments.worker_count(2, 1) == 1


def test_non_finite_run_ends_failed_with_the_reason():
    """A non-finite activation ends the run as `failed`, the reason in its record, and
    the record is strict JSON."""
    import json

    from hdca_mj import rollout
    from hdca_mj.agent.domain import load_domain
    domain = load_domain()
    env = rollout.make_env("I12", 1, 5.0, control_timestep=domain.param("cognition", "dt"))
    agent = rollout.make_agent(domain, "AR", env.physics.world_map())
    real = agent.step

    def poisoned(obs):
        action = real(obs)
        if agent.time > 1.0:
            agent.state.desires[0] = math.nan
        return action

    agent.step = poisoned
    outcome = rollout.rollout(env, [agent])
    rec = rollout.run_record(agent, "I12", outcome)
    assert rec["status"] == "failed"
    assert "non-finite" in rec["reason"]
    json.dumps(rec, allow_nan=False)


def test_too_small_file_system_fails_before_any_run(tmp_path, monkeypatch, capsys):
    import collections
    monkeypatch.chdir(tmp_path)
    (tmp_path / "e.toml").write_text(TINY)
    fake = collections.namedtuple("statvfs", "f_bavail f_frsize")(1, 4096)
    monkeypatch.setattr(os, "statvfs", lambda p: fake)
    assert cli.main(EXP_E) == 2
    err = capsys.readouterr().err
    assert "not enough space" in err and "4 KiB free" in err
    # nothing written: the folder the command made for its lock is removed with it
    assert not (tmp_path / "o").exists() or list((tmp_path / "o").iterdir()) == []


@pytest.mark.slow
def test_tiny_tmpfs_ends_with_one_line(tmp_path):
    """A full disk (a tiny tmpfs) ends `hdca experiment` with one line naming the file and
    exit 2, workers stopped, within seconds (root only; skipped elsewhere)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=24k", "tmpfs",
                                            str(mnt)], capture_output=True).returncode:
        pytest.skip("needs root to mount a tmpfs")
    try:
        (tmp_path / "e.toml").write_text(TINY.replace('starts = ["I12"]',
                                                      'starts = ["I12", "I21", "I30"]'))
        t0 = time.perf_counter()
        proc = subprocess.run([_script(), "experiment", str(tmp_path / "e.toml"), "--out",
                               str(mnt / "o"), "--workers", "2"], capture_output=True,
                              text=True, timeout=300)
        elapsed = time.perf_counter() - t0
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert "cannot write" in lines[0] and "No space left on device" in lines[0]
        assert str(mnt) in lines[0] and "/." not in lines[0]   # the real file, not a temp
        assert elapsed < 30
        assert _temp_files(mnt) == []
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_full_disk_in_run_names_the_output_not_a_temp(tmp_path, monkeypatch, capsys):
    """A full disk while `hdca run` writes its plot (saved atomically into the temporary
    file of the run's set of outputs) names trace.png, never a temporary file."""
    import errno

    from matplotlib.figure import Figure
    monkeypatch.chdir(tmp_path)

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(Figure, "savefig", full)
    assert cli.main(["run", "--agent", "AR", "--start", "I12", "--time-limit", "1",
                     "--out", "o"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert f"cannot write {Path('o') / 'trace.png'}: No space left on device" in err, err
    assert "/." not in err and ".tmp" not in err, err
    assert _temp_files(tmp_path) == []
    assert not (tmp_path / "o" / "run.json").exists()


@pytest.mark.slow
def test_resume_retrains_coefficients_changed_after_training(tmp_path, monkeypatch, capsys):
    """--resume with a coefficients file changed by hand (its config_hash still matching):
    the training is discarded, saying why, and run again; the file is rewritten."""
    import json
    monkeypatch.chdir(tmp_path)
    (tmp_path / "e.toml").write_text(TINY)
    assert cli.main(EXP_E) == 1                   # TINY's runs time out
    path = tmp_path / "o" / "e.coefficients.json"
    clean = json.loads(path.read_text())
    edited = {**clean, "belief": [[2 * v for v in row] for row in clean["belief"]]}
    path.write_text(json.dumps(edited))
    capsys.readouterr()
    assert cli.main(EXP_E + ["--resume"]) == 1
    out = capsys.readouterr().out
    assert "e: training in o/e.coefficients.json discarded (its coefficients do not match " \
           "their content_hash" in out and "training again" in out, out
    assert "(2 reused" in out, out   # the same coefficients trained again: runs kept
    assert json.loads(path.read_text())["belief"] == clean["belief"]


def test_huge_requests_are_refused_at_once(tmp_path, monkeypatch, capsys):
    """10^9 stress cases and a 10^12-point sweep are refused from their sizes alone, within
    seconds (no list of cases or grid points is built first)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "big.toml").write_text(
        '[sweep]\nexperiments = ["bi"]\n[parameters]\n' + "".join(
            f'"{p}" = {{ relative = {{ from = 0.5, to = 1.5, steps = 1000000 }} }}\n'
            for p in ("learning.gamma", "initial.intentions.GetPensFromSC")))
    for argv in (["stress", "--cases", "1000000000", "--out", "o"],
                 ["sweep", "big.toml", "--out", "o", "--serial"]):
        t0 = time.perf_counter()
        assert cli.main(argv) == 2
        assert time.perf_counter() - t0 < 10, argv
        assert "over the limit" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_stress_says_its_size_before_work(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["stress", "--cases", "2", "--errand-cases", "0", "--workers", "1",
                     "--out", "o"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("stress: 2 navigation cases and 0 errand cases: 2 runs, about "), first


# ---------------------------------------------------------------- one command per output
LOCKED = [
    (["run", "--agent", "AR", "--out", "o"], "o", True),
    (["experiment", "hbi", "--out", "o"], "o", True),
    (["reproduce", "--out", "o"], "o", True),
    (["ablate", "--out", "o"], "o", True),
    (["stress", "--out", "o"], "o", True),
    (["sweep", "anbi", "--out", "o", "--serial"], "o", True),
    (["sensitivity", "--out", "o", "--serial"], "o", True),
    (["bench", "--out", "o"], "o", True),
    (["world", "generate", "--rows", "2", "--cols", "2", "--out", "o"], "o", True),
    (["train", "hbi", "--out", "o/c.json"], "o/c.json", False),
    (["video", "--agents", "AR", "--out", "v.mp4"], "v.mp4", False),
    (["run", "--agent", "AR", "--out", "r", "--video", "v.mp4"], "v.mp4", False),
]


@pytest.mark.parametrize("argv, output, folder", LOCKED, ids=[" ".join(c[0][:2]) + " " + c[1]
                                                               for c in LOCKED])
def test_a_second_command_on_one_output_is_refused(argv, output, folder, tmp_path,
                                                   monkeypatch, capsys):
    """While a command holds an output (its lock file: util.lock), another command on it is
    refused at once: one line naming the output and the holder, exit 2, nothing written."""
    from hdca_mj.util import lock
    monkeypatch.chdir(tmp_path)
    with lock.holding(output, folder, "hdca experiment hbi --out o"):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        assert f"{output}: in use by another hdca command (pid {os.getpid()}: hdca " \
               "experiment hbi --out o, since " in err, err
        assert "valid choices are another output" in err, err
    assert _temp_files(tmp_path) == []               # the lock file gone with its holder
    assert not (tmp_path / "o").exists() and not (tmp_path / "r").exists()


def test_a_lock_left_by_a_killed_command_is_taken_over(tmp_path, monkeypatch, capsys):
    """A lock file whose holder was killed outright (no flock held, a dead pid in it) is
    taken over with one line saying so; the command runs and removes the lock after."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "o").mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (tmp_path / "o" / ".hdca.lock").write_text(f"{dead}\nhdca stress --out o\n2026-01-01\n")
    assert cli.main(["stress", "--cases", "0", "--errand-cases", "0", "--out", "o"]) == 0
    out = capsys.readouterr().out
    assert f"note: o: taking over the lock left by pid {dead}: hdca stress --out o, since " \
           "2026-01-01 (no longer running)" in out, out
    assert (tmp_path / "o" / "stress.json").exists()
    assert _temp_files(tmp_path) == []


@pytest.mark.slow
def test_two_processes_on_one_folder(tmp_path):
    """Two `hdca experiment` processes on one folder: the second is refused while the first
    runs (exit 2, one line naming the folder and the first's pid)."""
    (tmp_path / "e.toml").write_text(SLOW)
    first = subprocess.Popen([_script(), *EXP_E], cwd=tmp_path, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        first.stdout.readline()                        # under way, the lock held
        second = subprocess.run([_script(), *EXP_E], cwd=tmp_path, capture_output=True,
                                text=True, timeout=120)
        assert second.returncode == 2, second.stderr
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and f"o: in use by another hdca command (pid {first.pid}: " \
            "hdca experiment e.toml --out o" in lines[0], second.stderr
    finally:
        os.killpg(first.pid, signal.SIGTERM)
        first.communicate(timeout=60)
    assert _temp_files(tmp_path) == []


def _children(pid: int) -> list[int]:
    try:
        return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _running(pid: int) -> bool:
    """Alive and not a zombie (a reparented child may wait to be reaped)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc (Linux)")
def test_kill_9_of_the_main_process_ends_its_workers_quietly(tmp_path):
    """`kill -9` of an experiment's main process while its pool runs: the workers end
    within seconds (they do not finish their runs and fail to hand them back), and nothing
    prints a traceback or a BrokenPipeError."""
    _warm_compiled_kernels()
    (tmp_path / "e.toml").write_text(SLOW)
    proc = subprocess.Popen([_script(), *EXP_E, "--workers", "2"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    workers = []
    try:
        proc.stdout.readline()                       # under way
        deadline = time.monotonic() + 60
        while len(workers) < 2 and time.monotonic() < deadline:
            time.sleep(0.5)                          # the pool's workers (and its tracker)
            workers = _children(proc.pid)
        assert len(workers) >= 2, workers
        time.sleep(2.0)                              # ... and running
        os.kill(proc.pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=30)      # stderr closes when every worker ends
        deadline = time.monotonic() + 10
        while any(_running(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [w for w in workers if _running(w)]
        assert "Traceback" not in err and "BrokenPipeError" not in err, err
    finally:
        for w in workers:
            with contextlib.suppress(ProcessLookupError):
                os.kill(w, signal.SIGKILL)
        proc.kill()
