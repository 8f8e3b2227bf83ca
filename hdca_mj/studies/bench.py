"""`hdca bench`: speed figures, each a ratio or a rate measured within one run.

These machines are shared and noisy, so every cost is compared with raw MuJoCo physics
measured in the same run, on the same states: a closed-loop run's controls are recorded and
replayed open-loop with `mujoco.mj_step` from the same initial state (the replay reproduces
the trajectory exactly). Both sides are timed per control step, over N repeats taken in
turns; per step the best of the N is kept and the bests are summed (a step is shorter than a
scheduler time slice, so the best is one that no other process interrupted; see
`_per_tick_best`).

Figures (name, unit, goal):
  suite_step_ratio        suite env.step / raw mj_step, same physics steps         <= 1.3
  rollout_ratio           closed-loop AR errand run / raw physics of its steps      <= 1.15
  rollout_ratio_without_agent  the same run, actions replayed at no cost / raw      reported
  physics_us_per_step     raw mj_step of the office, 1 and 3 couriers (the anchor)  reported
  agent_us_per_tick       HDCAAgent.step per control tick, in the closed loop       reported
  observation_us_per_tick the suite's observation per control tick, closed loop     reported
  video_memory_ratio      peak resident memory, 120 s over 30 s three-courier video <= 1.1
  reproduce_wall_s        `hdca reproduce` without video, 2 workers                  <= 90 s
  ablate_wall_s           `hdca ablate`, 2 workers                                   <= 240 s
  video_fps               three-agent video, render + panel + encode, 640x480      >= 60 fps
With `sweep` (`hdca bench --sweep`, about 6 minutes; needs the sweep extra):
  sweep_scaling_2_workers  a fixed sweep on 1 Ray worker / the same on 2       >= 1.8
  sweep_overhead           that sweep on 1 Ray worker / in one plain process    <= 1.1
                           (the two alternate; each figure the best of 2 passes)
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from hdca_mj import rollout
from hdca_mj.agent.domain import load_domain
from hdca_mj.util.atomic import write_json_atomic


def _replay_ticks(env, initial: mujoco.MjData, controls: list[np.ndarray], n_sub: int
                  ) -> np.ndarray:
    """Wall time (s) of each control step of replaying `controls` with raw mj_step."""
    m = env.physics.model.ptr
    d = mujoco.MjData(m)
    mujoco.mj_copyData(d, m, initial)
    out = np.empty(len(controls))
    clock = time.perf_counter
    for i, ctrl in enumerate(controls):
        t0 = clock()
        d.ctrl[:] = ctrl
        mujoco.mj_step(m, d, n_sub)
        out[i] = clock() - t0
    return out


def _replay_cost(env, initial: mujoco.MjData, controls: list[np.ndarray], n_sub: int,
                 repeats: int) -> float:
    """Wall time of replaying `controls` with raw mj_step: per control step the best of
    `repeats` replays, summed (see `_per_tick_best`)."""
    return float(np.min([_replay_ticks(env, initial, controls, n_sub)
                         for _ in range(repeats)], axis=0).sum())


# Timing on a loaded machine. A whole run (a few tenths of a second) is preempted many times
# when other processes share the cores, so best-of-N over whole runs still mixes in their
# time. A control step takes well under a millisecond, less than a scheduler time slice: so
# every side is timed per control step, each step's best over the repeats is kept (the runs
# are deterministic, so step i is the same work in every repeat), and the bests are summed.
# Both sides of every ratio are measured the same way, in turns.
def _per_tick_best(samples: list[np.ndarray]) -> np.ndarray:
    n = min(len(x) for x in samples)
    return np.min([x[:n] for x in samples], axis=0)


def suite_step_ratio(repeats: int = 5, steps: int = 300, n_robots: int = 1) -> dict:
    """env.step against raw mj_step for the same physics steps (pseudo-random wheels)."""
    # At 0.05 s (10 physics steps per env.step), not the suite's default 0.1 s: the stricter
    # measure of the suite's own cost per control step, as the goal was set.
    env = rollout.make_env(_showcase(), n_robots, 1000.0, control_timestep=0.05)
    n_sub = int(round(env.control_timestep() / env.physics.model.opt.timestep))
    rng = np.random.default_rng(0)
    spec = env.action_spec()
    actions = rng.uniform(spec.minimum, spec.maximum, size=(steps, spec.shape[0])) * 0.5
    actions[:, 2::3] = 0.0
    # The initial state and the controls the task sets (untimed), for the raw replay.
    env.reset()
    m = env.physics.model.ptr
    initial = mujoco.MjData(m)
    mujoco.mj_copyData(initial, m, env.physics.data.ptr)
    controls = []
    for a in actions:
        env.step(a)
        controls.append(env.physics.data.ctrl.copy())
    clock = time.perf_counter
    env_ticks, raw_ticks = [], []
    for _ in range(repeats):
        env.reset()
        ticks = np.empty(steps)
        for i, a in enumerate(actions):
            t0 = clock()
            env.step(a)
            ticks[i] = clock() - t0
        env_ticks.append(ticks)
        raw_ticks.append(_replay_ticks(env, initial, controls, n_sub))
    best_env = _per_tick_best(env_ticks).sum()
    raw = _per_tick_best(raw_ticks).sum()
    return {"ratio": best_env / raw, "env_us": best_env / steps * 1e6,
            "raw_us": raw / steps * 1e6}


def _showcase() -> str:
    """The office's showcase start (the paper's section-1 example), where the figures are
    measured."""
    from hdca_mj.suite.world import load_world
    return load_world().showcase_start


def _recorded_run(kinds: list[str], start: str | None = None):
    """A closed-loop run of `kinds` (one per courier): its environment, initial state and
    the controls of each control step (for the raw replay)."""
    domain = load_domain()
    start = start or _showcase()
    env = rollout.make_env(start, len(kinds), rollout.DEFAULT_TIME_LIMIT,
                           control_timestep=domain.param("cognition", "dt"))
    world_map = env.physics.world_map()
    agents = [rollout.make_agent(domain, kind, world_map, courier=k)
              for k, kind in enumerate(kinds)]
    recorded, initial_box = [], [None]

    def keep(env_, timestep, agents_):
        if initial_box[0] is None:
            initial_box[0] = mujoco.MjData(env_.physics.model.ptr)
            mujoco.mj_copyData(initial_box[0], env_.physics.model.ptr, env_.physics.data.ptr)
        else:
            recorded.append(env_.physics.data.ctrl.copy())

    rollout.rollout(env, agents, on_step=keep)
    return domain, env, initial_box[0], recorded


def _closed_loop_ticks(env, agents) -> tuple[np.ndarray, float]:
    """Wall time (s) of each control step of a closed-loop rollout (agents, suite, the
    rollout's checks: from one on_step call to the next), and of the whole run."""
    clock = time.perf_counter
    marks = []
    t0 = clock()
    rollout.rollout(env, agents, on_step=lambda *_: marks.append(clock()))
    total = clock() - t0
    return np.diff(marks), total


def rollout_ratio(repeats: int = 5, start: str | None = None) -> dict:
    """A closed-loop AR errand run (agent + suite + rollout) against raw physics of the same
    steps: per control step the best of `repeats` on each side (taken in turns), summed.
    `run_s`/`raw_s` are those sums; `whole_run_s` the best whole closed-loop run."""
    domain, env, initial, controls = _recorded_run(["AR"], start)
    n_sub = int(round(env.control_timestep() / env.physics.model.opt.timestep))
    world_map = env.physics.world_map()
    closed, raw, whole = [], [], np.inf
    for _ in range(repeats):
        ticks, total = _closed_loop_ticks(env, [rollout.make_agent(domain, "AR", world_map)])
        closed.append(ticks)
        whole = min(whole, total)
        raw.append(_replay_ticks(env, initial, controls, n_sub))
    run_s, raw_s = _per_tick_best(closed).sum(), _per_tick_best(raw).sum()
    return {"ratio": run_s / raw_s, "steps": len(controls) * n_sub, "run_s": run_s,
            "raw_s": raw_s, "whole_run_s": whole}


class _Replay:
    """An agent that replays recorded actions (it costs next to nothing): the rollout with
    it is the environment and the rollout's own loop alone."""

    keeps_observation = False       # (as HDCAAgent: the rollout's loop is the same)

    def __init__(self, actions: list[np.ndarray]):
        self.actions, self.i = actions, 0

    @property
    def finished(self) -> bool:
        return self.i >= len(self.actions)

    def step(self, observation) -> np.ndarray:
        self.i += 1
        return self.actions[self.i - 1]


def replayed_rollout_ratio(repeats: int = 5, start: str | None = None) -> dict:
    """`rollout_ratio`'s AR run beside the same run with its actions replayed by an agent
    that costs nothing (`_Replay`: the same physics, observation, action, dm-control step
    and rollout checks), each against raw physics, the three in turns, per tick the best:
    `ratio` as in `rollout_ratio`, `replayed_ratio` what the loop costs without the agent."""
    domain, env, initial, controls = _recorded_run(["AR"], start)
    n_sub = int(round(env.control_timestep() / env.physics.model.opt.timestep))
    world_map = env.physics.world_map()
    agent, actions = rollout.make_agent(domain, "AR", world_map), []
    step = agent.step
    agent.step = lambda observation: actions.append(step(observation).copy()) or actions[-1]
    rollout.rollout(env, [agent])
    closed, replayed, raw = [], [], []
    for _ in range(repeats):
        closed.append(_closed_loop_ticks(env, [rollout.make_agent(domain, "AR", world_map)])[0])
        replayed.append(_closed_loop_ticks(env, [_Replay(actions)])[0])
        raw.append(_replay_ticks(env, initial, controls, n_sub))
    run_s, replay_s, raw_s = (_per_tick_best(x).sum() for x in (closed, replayed, raw))
    return {"ratio": run_s / raw_s, "replayed_ratio": replay_s / raw_s,
            "agent_us": (run_s - replay_s) / len(controls) * 1e6,
            "raw_us": raw_s / len(controls) * 1e6}


def physics_us_per_step(n_robots: int, repeats: int = 3) -> float:
    """Raw mj_step of the office with `n_robots` couriers (us per physics step), on the
    controls of a closed-loop errand run (AR, then ANR)."""
    kinds = ["AR", "ANR", "ANR"][:n_robots]
    _, env, initial, controls = _recorded_run(kinds)
    n_sub = int(round(env.control_timestep() / env.physics.model.opt.timestep))
    raw = _replay_cost(env, initial, controls, n_sub, repeats)
    return raw / (len(controls) * n_sub) * 1e6


def tick_costs(repeats: int = 3, start: str | None = None) -> dict:
    """Per control tick of a closed-loop AR run: the agent's step and the suite's observation
    (us; per tick the best of `repeats` runs, then the mean), each timed where the rollout
    calls it."""
    domain = load_domain()
    start = start or _showcase()
    env = rollout.make_env(start, 1, rollout.DEFAULT_TIME_LIMIT,
                           control_timestep=domain.param("cognition", "dt"))
    task = env.task
    clock = time.perf_counter
    agent_ticks, obs_ticks = [], []
    for _ in range(repeats):
        agent = rollout.make_agent(domain, "AR", env.physics.world_map())
        spent_agent, spent_obs = [], []
        step, observe = agent.step, task.get_observation

        def timed_step(observation):
            t0 = clock()
            out = step(observation)
            spent_agent.append(clock() - t0)
            return out

        def timed_observation(physics):
            t0 = clock()
            out = observe(physics)
            spent_obs.append(clock() - t0)
            return out

        agent.step, task.get_observation = timed_step, timed_observation
        try:
            rollout.rollout(env, [agent])
        finally:
            del task.get_observation          # back to the class's method
        agent_ticks.append(np.array(spent_agent))
        obs_ticks.append(np.array(spent_obs))
    return {"agent_us": _per_tick_best(agent_ticks).mean() * 1e6,
            "observation_us": _per_tick_best(obs_ticks).mean() * 1e6}


def _video_peak_rss(seconds: float, fps: float) -> dict:
    """Records a three-courier video (AR, ANR, ANR from I00, the start where ANR takes
    longest, 89 s; time limit `seconds`) in a fresh Python process; its peak resident memory
    (MB, getrusage ru_maxrss) and length."""
    code = ("import json, resource, sys, tempfile, pathlib\n"
            "from hdca_mj.outputs import video\n"
            "from hdca_mj.agent.domain import load_domain\n"
            "with tempfile.TemporaryDirectory() as d:\n"
            "    results, st = video.record_with_stats(load_domain(), ['AR', 'ANR', 'ANR'], None,\n"
            "        pathlib.Path(d) / 'm.mp4', None, float(sys.argv[1]), float(sys.argv[2]),\n"
            "        640, 480, 0)\n"
            "print(json.dumps({'rss_kb': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,\n"
            "    'frames': st['frames'],\n"
            "    'sim_s': max(float(r.trace['time'][-1]) for r in results)}))\n")
    out = subprocess.run([sys.executable, "-c", code, str(seconds), str(fps)],
                         capture_output=True, text=True, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    # ru_maxrss is in kilobytes on Linux (bytes on macOS).
    scale = 1.0 / 1024 if sys.platform != "darwin" else 1.0 / 2 ** 20
    return {"rss_mb": result["rss_kb"] * scale, "frames": result["frames"],
            "sim_s": result["sim_s"]}


def video_memory_ratio(long_s: float = 120.0, short_s: float = 30.0, fps: float = 20) -> dict:
    """Peak resident memory of a `long_s` three-courier video over a `short_s` one, each in
    a fresh process: a writer that streams frames keeps it near 1."""
    long, short = _video_peak_rss(long_s, fps), _video_peak_rss(short_s, fps)
    return {"ratio": long["rss_mb"] / short["rss_mb"], "long": long, "short": short}


def reproduce_wall(workers: int = 2) -> float:
    from hdca_mj.harness import experiments
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        experiments.run_experiments(["hebbian", "bi", "hbi", "geography"], tmp,
                                    workers=workers)
        return time.perf_counter() - t0


def ablate_wall(workers: int = 2) -> float:
    """`hdca ablate`'s experiments (experiments/ablations/*.toml), wall seconds."""
    from hdca_mj.studies import ablate as ablations
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        ablations.run(Path(tmp), workers=workers, progress=lambda s: None)
        return time.perf_counter() - t0


BENCH_SWEEP = """
[sweep]
description = "the fixed sweep of hdca bench --sweep: 5.2 at two GetPensFromSC levels"
experiments = ["bi"]
[parameters]
"initial.intentions.GetPensFromSC" = { values = [4.5, 4.8] }
"""


def _warm_worker(_) -> int:
    """Imports what a sweep task imports (MuJoCo, dm-control, the agent), then waits a little
    so that each of the instance's workers gets one."""
    import os
    from hdca_mj.harness import experiments  # noqa: F401
    time.sleep(0.5)
    return os.getpid()


def sweep_walls(progress: Callable[[str], None] = print, repeats: int = 2) -> dict:
    """Wall times of one fixed sweep (2 points of the 5.2 experiment, 194 tasks): in this
    process, on a local Ray instance with 1 worker, with 2 workers. Ray's start-up and each
    worker's first imports are measured apart (they are paid once per sweep, not per run).

    The machine is shared, so one slow pass says little: the plain-process and the 1-worker
    passes alternate `repeats` times (the Ray instance idles during the plain pass, so both
    see its background processes), and each figure is the best of its passes."""
    from hdca_mj.studies import sweep
    walls: dict[str, list[float]] = {"serial": [], "ray1": [], "ray2": []}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_sweep.toml"
        path.write_text(BENCH_SWEEP)
        quiet = lambda s: None

        def timed(key, **kwargs):
            t0 = time.perf_counter()
            sweep.run_sweep(path, Path(tmp) / f"{key}{len(walls[key])}", say=quiet, tty=False,
                            **kwargs)
            walls[key].append(time.perf_counter() - t0)
            progress(f"  {key}, pass {len(walls[key])}: {walls[key][-1]:.1f} s")

        for workers in (1, 2):
            engine = sweep.RayEngine(workers)
            try:
                t0 = time.perf_counter()
                engine.ray.get([engine.submit(_warm_worker, i) for i in range(workers)])
                out[f"ray{workers}_start_s"] = engine.start_s + time.perf_counter() - t0
                for _ in range(repeats):
                    if workers == 1:
                        timed("serial", serial=True)
                    timed(f"ray{workers}", engine=engine)
            finally:
                engine.close()
    for key, values in walls.items():
        out[f"{key}_s"] = min(values)
        out[f"{key}_passes_s"] = [round(v, 2) for v in values]
    return out


def run(out: Path, quick: bool = False, progress: Callable[[str], None] = print,
        sweep: bool = False) -> dict:
    """Measures every figure, prints a table and writes OUT/bench.json."""
    from hdca_mj.outputs import video
    figures = []

    def add(name, value, unit, goal, note=""):
        figures.append({"name": name, "value": round(float(value), 4), "unit": unit,
                        "goal": goal, "note": note})
        progress(f"  {name}: {value:.3f} {unit} (goal {goal}){'  ' + note if note else ''}")

    reps = 2 if quick else 5
    progress("suite step cost ...")
    s1 = suite_step_ratio(reps, n_robots=1)
    add("suite_step_ratio", s1["ratio"], "x", "<= 1.3",
        f"1 courier: env.step {s1['env_us']:.0f} us vs raw {s1['raw_us']:.0f} us per control step")
    s3 = suite_step_ratio(reps, n_robots=3)
    add("suite_step_ratio_3_couriers", s3["ratio"], "x", "(reported)",
        f"3 couriers: env.step {s3['env_us']:.0f} us vs raw {s3['raw_us']:.0f} us")
    progress("closed-loop rollout cost ...")
    r = rollout_ratio(2 if quick else 5)
    add("rollout_ratio", r["ratio"], "x", "<= 1.15",
        f"AR from {_showcase()}: {r['run_s']:.3f} s vs raw physics {r['raw_s']:.3f} s ({r['steps']} "
        f"steps; best whole run {r['whole_run_s']:.3f} s)")
    rr = replayed_rollout_ratio(2 if quick else 5)
    add("rollout_ratio_without_agent", rr["replayed_ratio"], "x", "(reported)",
        f"the same AR run, its actions replayed by an agent that costs nothing: what the "
        f"loop (suite, dm-control, rollout) costs alone; with the agent {rr['ratio']:.3f}, "
        f"the agent {rr['agent_us']:.0f} us per tick")
    progress("physics, agent and observation per step ...")
    for n in (1, 3):
        add(f"physics_us_per_step_{n}_courier{'s' if n > 1 else ''}",
            physics_us_per_step(n, 2 if quick else 3), "us", "(reported)",
            f"raw mj_step of the office, {n} courier{'s' if n > 1 else ''}, errand-run controls")
    t = tick_costs(1 if quick else 3)
    add("agent_us_per_tick", t["agent_us"], "us", "(reported)",
        f"HDCAAgent.step of AR from {_showcase()}, per 0.1 s control tick, in the closed loop")
    add("observation_us_per_tick", t["observation_us"], "us", "(reported)",
        "the suite's observation (pose, sensors, obstacle offsets, free distance) per tick")
    progress("video memory (two videos, each in a fresh process) ...")
    long_s, short_s, fps = (20.0, 5.0, 5) if quick else (120.0, 30.0, 20)
    vm = video_memory_ratio(long_s, short_s, fps)
    add("video_memory_ratio", vm["ratio"], "x", "<= 1.1",
        f"peak RSS {vm['long']['rss_mb']:.0f} MB ({vm['long']['frames']} frames, "
        f"{vm['long']['sim_s']:.1f} s simulated; time limit {long_s:g} s) over "
        f"{vm['short']['rss_mb']:.0f} MB ({vm['short']['frames']} frames, "
        f"{vm['short']['sim_s']:.1f} s; {short_s:g} s), three couriers, {fps} fps")
    progress("video throughput ...")
    v = video.measure_fps(640, 480, seconds=5.0 if quick else 10.0)
    add("video_fps", v["video_fps"], "frames/s", ">= 60",
        f"render {v['render_ms']:.1f} ms, panel {v['panel_ms']:.1f} ms, "
        f"encode {v['encode_ms']:.1f} ms per frame")
    if quick:
        progress("reproduce_wall_s: skipped (--quick)")
    else:
        progress("hdca reproduce (no video, 2 workers: 3 headings, and geography) ...")
        add("reproduce_wall_s", reproduce_wall(2), "s", "<= 90")
        progress("hdca ablate (2 workers) ...")
        add("ablate_wall_s", ablate_wall(2), "s", "<= 240")
    if sweep:
        progress("sweep on Ray (1 and 2 workers) and in one process ...")
        w = sweep_walls(progress)
        add("sweep_scaling_2_workers", w["ray1_s"] / w["ray2_s"], "x", ">= 1.8",
            f"1 worker {w['ray1_s']:.1f} s, 2 workers {w['ray2_s']:.1f} s, best of "
            f"{w['ray1_passes_s']} and {w['ray2_passes_s']} (Ray start-up "
            f"{w['ray1_start_s']:.1f} s, {w['ray2_start_s']:.1f} s, not counted)")
        add("sweep_overhead", w["ray1_s"] / w["serial_s"], "x", "<= 1.1",
            f"1 Ray worker {w['ray1_s']:.1f} s, one plain process {w['serial_s']:.1f} s, best "
            f"of alternating passes {w['ray1_passes_s']} and {w['serial_passes_s']}")
    else:
        progress("sweep figures: skipped (hdca bench --sweep)")
    result = {"figures": figures}
    write_json_atomic(Path(out) / "bench.json", result)
    progress("")
    progress(f"{'figure':32} {'value':>10} {'unit':9} goal")
    for f in figures:
        progress(f"{f['name']:32} {f['value']:10.3f} {f['unit']:9} {f['goal']}")
    progress(f"wrote {Path(out) / 'bench.json'}")
    return result


# ------------------------------------------------------------------------- setup figures
_SETUP_CODE = """\
import json, resource, sys, time
from hdca_mj import rollout
from hdca_mj.agent.domain import load_domain
from hdca_mj.suite.world import load_world
world, domain_name = sys.argv[1], sys.argv[2] or None
domain = load_domain(domain_name) if domain_name else load_domain()
w = load_world(world)
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
env = rollout.make_env(w.default_start, world=world, domain=domain)
env.reset()
t1 = time.perf_counter()
rollout.make_agent(domain, "AR", env.physics.world_map())
t2 = time.perf_counter()
print(json.dumps({"observation_s": t1 - t0, "planner_s": t2 - t1,
                  "rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  "imports_rss_kb": rss0, "intersections": len(w.intersections)}))
"""


def setup_cost(world: str, domain: str | None = None) -> dict:
    """Seconds from `make_env` to the first observation (the observation's per-cell tables),
    then to an AR agent (the planner's tables), and the peak resident memory (MB, ru_maxrss),
    of `world` in a fresh Python process (nothing built before, nothing shared)."""
    out = subprocess.run([sys.executable, "-c", _SETUP_CODE, str(world), domain or ""],
                         capture_output=True, text=True, check=True)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    scale = 1.0 / 1024 if sys.platform != "darwin" else 1.0 / 2 ** 20
    return {"observation_s": r["observation_s"], "planner_s": r["planner_s"],
            "setup_s": r["observation_s"] + r["planner_s"], "rss_mb": r["rss_kb"] * scale,
            "imports_rss_mb": r["imports_rss_kb"] * scale, "intersections": r["intersections"]}


def run_setup(out: Path, sizes=(8, 16, 32), world: str | None = None,
              domain: str | None = None, progress: Callable[[str], None] = print) -> dict:
    """`hdca bench --setup`: `setup_cost` of generated N x N grid offices (each N of
    `sizes`; `hdca_mj.suite.generate.grid_world`, no closed hallways) and of `world` if
    given; goal for 32 x 32 (1,024 intersections): under 5 s and 1 GB. Writes
    OUT/bench_setup.json."""
    from hdca_mj.suite.generate import grid_world
    figures = []
    with tempfile.TemporaryDirectory() as tmp:
        cases = [(f"grid{n}x{n}", str(grid_world(n, n, out_dir=tmp))) for n in sizes]
        if world is not None:
            cases.append((str(world), str(world)))
        for name, path in cases:
            progress(f"setup of {name} (a fresh process) ...")
            c = setup_cost(path, domain)
            c["world"] = name
            figures.append(c)
            progress(f"  {name}: {c['intersections']} intersections, observation "
                     f"{c['observation_s']:.2f} s, planner {c['planner_s']:.2f} s, total "
                     f"{c['setup_s']:.2f} s, peak RSS {c['rss_mb']:.0f} MB (imports "
                     f"{c['imports_rss_mb']:.0f} MB)")
    result = {"setup": figures, "goal": "32x32: setup_s < 5, rss_mb < 1024"}
    write_json_atomic(Path(out) / "bench_setup.json", result)
    progress(f"wrote {Path(out) / 'bench_setup.json'}")
    return result
