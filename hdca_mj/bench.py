"""`hdca bench`: speed figures, each a ratio or a rate measured within one run.

These machines are shared and noisy, so every cost is compared with raw MuJoCo physics
measured in the same run, on the same states: a closed-loop run's controls are recorded and
replayed open-loop with `mujoco.mj_step` from the same initial state (the replay reproduces
the trajectory exactly). Best-of-N timings on both sides.

Figures (name, unit, goal):
  suite_step_ratio  suite env.step / raw mj_step, same physics steps        <= 1.3
  rollout_ratio     closed-loop AR errand run / raw physics of its steps     <= 2.0
  reproduce_wall_s  `hdca reproduce` without video, 2 workers                 <= 60 s
  video_fps         three-agent video, render + panel + encode, 640x480      >= 60 fps
With `sweep` (`hdca bench --sweep`, about 2 minutes; needs the sweep extra):
  sweep_scaling_2_workers  a fixed sweep on 1 Ray worker / the same on 2       >= 1.8
  sweep_overhead           that sweep on 1 Ray worker / in one plain process    <= 1.1
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from hdca_mj import rollout
from hdca_mj.agent.domain import load_domain
from hdca_mj.atomic import write_json_atomic


def _replay_cost(env, initial: mujoco.MjData, controls: list[np.ndarray], n_sub: int,
                 repeats: int) -> float:
    """Best wall time of replaying `controls` (one per control step) with raw mj_step."""
    m = env.physics.model.ptr
    d = mujoco.MjData(m)
    best = np.inf
    for _ in range(repeats):
        mujoco.mj_copyData(d, m, initial)
        t0 = time.perf_counter()
        for ctrl in controls:
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d, n_sub)
        best = min(best, time.perf_counter() - t0)
    return best


def suite_step_ratio(repeats: int = 5, steps: int = 300, n_robots: int = 1) -> dict:
    """env.step against raw mj_step for the same physics steps (pseudo-random wheels)."""
    # At 0.05 s (10 physics steps per env.step), not the suite's default 0.1 s: the stricter
    # measure of the suite's own cost per control step, as the goal was set.
    env = rollout.make_env("I12", n_robots, 1000.0, control_timestep=0.05)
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
    best_env = np.inf
    for _ in range(repeats):
        env.reset()
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        best_env = min(best_env, time.perf_counter() - t0)
    raw = _replay_cost(env, initial, controls, n_sub, repeats)
    return {"ratio": best_env / raw, "env_us": best_env / steps * 1e6,
            "raw_us": raw / steps * 1e6}


def rollout_ratio(repeats: int = 3, start: str = "I12") -> dict:
    """A closed-loop AR errand run (agent + suite + rollout) against raw physics."""
    domain = load_domain()
    env = rollout.make_env(start, 1, rollout.DEFAULT_TIME_LIMIT,
                           control_timestep=domain.param("cognition", "dt"))
    n_sub = int(round(env.control_timestep() / env.physics.model.opt.timestep))
    best = np.inf
    for _ in range(repeats):
        agent = rollout.make_agent(domain, "AR", env.physics.office_map())
        t0 = time.perf_counter()
        rollout.rollout(env, [agent])
        best = min(best, time.perf_counter() - t0)
    # Record the run's controls and its initial state (untimed), then replay them.
    agent = rollout.make_agent(domain, "AR", env.physics.office_map())
    recorded = []

    def keep(env_, timestep, agents):
        if initial_box[0] is None:
            initial_box[0] = mujoco.MjData(env_.physics.model.ptr)
            mujoco.mj_copyData(initial_box[0], env_.physics.model.ptr, env_.physics.data.ptr)
        else:
            recorded.append(env_.physics.data.ctrl.copy())

    initial_box = [None]
    rollout.rollout(env, [agent], on_step=keep)
    controls, initial = recorded, initial_box[0]
    raw = _replay_cost(env, initial, controls, n_sub, repeats)
    return {"ratio": best / raw, "steps": len(controls) * n_sub, "run_s": best, "raw_s": raw}


def reproduce_wall(workers: int = 2) -> float:
    from hdca_mj import experiments
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        experiments.run_experiments(["hebbian", "bi", "hbi", "geography"], tmp,
                                    workers=workers)
        return time.perf_counter() - t0


def ablate_wall(workers: int = 2) -> float:
    """`hdca ablate`'s experiments (experiments/ablations/*.toml), wall seconds."""
    from hdca_mj import ablations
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
    from hdca_mj import experiments  # noqa: F401
    time.sleep(0.5)
    return os.getpid()


def sweep_walls(progress: Callable[[str], None] = print) -> dict:
    """Wall times of one fixed sweep (2 points of the 5.2 experiment, 72 runs): in this
    process, on a local Ray instance with 1 worker, with 2 workers. Ray's start-up and each
    worker's first imports are measured apart (they are paid once per sweep, not per run)."""
    from hdca_mj import sweep
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_sweep.toml"
        path.write_text(BENCH_SWEEP)
        quiet = lambda s: None
        t0 = time.perf_counter()
        sweep.run_sweep(path, Path(tmp) / "serial", serial=True, say=quiet, tty=False)
        out["serial_s"] = time.perf_counter() - t0
        progress(f"  plain process: {out['serial_s']:.1f} s")
        for workers in (1, 2):
            engine = sweep.RayEngine(workers)
            try:
                t0 = time.perf_counter()
                engine.ray.get([engine.submit(_warm_worker, i) for i in range(workers)])
                warm = time.perf_counter() - t0
                t0 = time.perf_counter()
                sweep.run_sweep(path, Path(tmp) / f"ray{workers}", engine=engine, say=quiet,
                                tty=False)
                out[f"ray{workers}_s"] = time.perf_counter() - t0
                out[f"ray{workers}_start_s"] = engine.start_s + warm
            finally:
                engine.close()
            progress(f"  Ray, {workers} worker(s): {out[f'ray{workers}_s']:.1f} s (start-up "
                     f"{out[f'ray{workers}_start_s']:.1f} s apart)")
    return out


def run(out: Path, quick: bool = False, progress: Callable[[str], None] = print,
        sweep: bool = False) -> dict:
    """Measures every figure, prints a table and writes OUT/bench.json."""
    from hdca_mj import video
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
    r = rollout_ratio(2 if quick else 3)
    add("rollout_ratio", r["ratio"], "x", "<= 2.0",
        f"AR from I12: {r['run_s']:.2f} s vs raw physics {r['raw_s']:.2f} s ({r['steps']} steps)")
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
            f"1 worker {w['ray1_s']:.1f} s, 2 workers {w['ray2_s']:.1f} s (Ray start-up "
            f"{w['ray1_start_s']:.1f} s, {w['ray2_start_s']:.1f} s, not counted)")
        add("sweep_overhead", w["ray1_s"] / w["serial_s"], "x", "<= 1.1",
            f"1 Ray worker {w['ray1_s']:.1f} s, one plain process {w['serial_s']:.1f} s")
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
