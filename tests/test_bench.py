"""`hdca bench` writes its figures in the agreed format (speed is measured there, never
asserted by a timed test)."""
import json

import pytest

from hdca_mj.studies import bench

pytestmark = pytest.mark.slow


def test_bench_quick_writes_every_figure(tmp_path):
    bench.run(tmp_path, quick=True, progress=lambda s: None)
    figures = json.loads((tmp_path / "bench.json").read_text())["figures"]
    names = {f["name"] for f in figures}
    assert {"suite_step_ratio", "rollout_ratio", "rollout_ratio_without_agent", "video_fps"} <= names
    for f in figures:
        assert set(f) >= {"name", "value", "unit", "goal"}
        assert f["value"] > 0


def test_replayed_actions_give_the_closed_loop_run():
    """`replayed_rollout_ratio`'s agent-free run is the AR run itself: replaying its actions
    gives the same contacts, clearance and final observation (the same physics)."""
    import numpy as np
    from hdca_mj import rollout
    domain, env, _, _ = bench._recorded_run(["AR"])
    agent, actions = rollout.make_agent(domain, "AR", env.physics.world_map()), []
    step = agent.step
    agent.step = lambda observation: actions.append(step(observation).copy()) or actions[-1]
    closed = rollout.rollout(env, [agent])
    pose = env.physics.courier_poses().copy()
    replayed = rollout.rollout(env, [bench._Replay(actions)])
    assert replayed["min_clearance_m"].tolist() == closed["min_clearance_m"].tolist()
    assert replayed["wall_contacts"].tolist() == closed["wall_contacts"].tolist()
    assert np.array_equal(env.physics.courier_poses(), pose)
    assert closed["errands_done"].all() and replayed["errands_done"].all()
