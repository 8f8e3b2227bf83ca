"""hdca_mj.pettingzoo: the suite as a PettingZoo ParallelEnv, one agent per courier: it passes
PettingZoo's API and seed tests, its per-courier observations lie in bounded float32 spaces,
a courier that has done its errands leaves the game while the others go on, and HDCA agents
drive any of the couriers with the same runs as `hdca_mj.rollout`."""
import warnings

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="the pettingzoo extra is not installed")

import hdca_mj
import hdca_mj.pettingzoo  # noqa: E402
from hdca_mj import rollout  # noqa: E402
from hdca_mj.adapters import pettingzoo as adapter  # noqa: E402
from hdca_mj.agent.domain import load_domain  # noqa: E402
from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

N_ERRANDS = 4     # the office's errands
STEP_COST = hdca_mj.pettingzoo.TIME_COST_PER_S * 0.1


@pytest.mark.parametrize("n_robots", [1, 2, 3])
def test_parallel_api_test_passes(n_robots):
    # 3 s: the API test sees the couriers truncated at the time limit, and a second episode.
    # It warns (and does not fail) where a dict misses a live agent or has a dead one: here
    # any warning fails.
    env = hdca_mj.pettingzoo.parallel_env(n_robots=n_robots, start="random", time_limit=3.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=40)
    assert env.possible_agents == [f"courier{k}" for k in range(n_robots)]
    assert env.agents == []          # every courier truncated at 3 s


def test_parallel_seed_test_passes():
    parallel_seed_test(lambda: hdca_mj.pettingzoo.parallel_env(n_robots=2, start="random"),
                       num_cycles=20)


def test_per_courier_spaces_and_observations():
    env = hdca_mj.pettingzoo.parallel_env(n_robots=3, start="random")
    spec = env.dm_env.observation_spec()
    obs, infos = env.reset(seed=5)
    assert set(obs) == set(infos) == set(env.agents) == set(env.possible_agents)
    full = env.dm_timestep.observation
    for k, agent in enumerate(env.possible_agents):
        space = env.observation_space(agent)
        assert space is env.observation_space(agent)
        assert set(space) == set(spec)        # every key of the suite, no list of them here
        assert space.contains(obs[agent])
        for key, box in space.items():
            assert box.dtype == np.float32
            if key == "time":
                assert box.shape == (1,) and box.high[0] == 150.0
                np.testing.assert_array_equal(obs[agent][key], np.float32(full[key]))
            else:
                assert box.shape == spec[key].shape[1:], key
                np.testing.assert_array_equal(obs[agent][key], np.float32(full[key][k]))
        action = env.action_space(agent)
        assert action is env.action_space(agent)
        assert action.shape == (3,) and action.dtype == np.float64
        np.testing.assert_array_equal(action.low, [-30.0, -30.0, 0.0])
        np.testing.assert_array_equal(action.high, [30.0, 30.0, 1.0])
        assert infos[agent] == {"errands_done": 0, "errands_fraction": 0.0}
    unbounded = {key for key, box in env.observation_space("courier0").items()
                 if not box.is_bounded()}
    # (and, with several couriers, the others' velocities)
    assert unbounded == ({"wheel_speed"} if env.max_num_agents == 1
                         else {"wheel_speed", "courier_velocity"})
    obs, rewards, terminations, truncations, infos = env.step(
        {agent: env.action_space(agent).sample() for agent in env.agents})
    for agent in env.possible_agents:
        assert env.observation_space(agent).contains(obs[agent])
        assert rewards[agent] == pytest.approx(-STEP_COST)   # no errand: the step's cost
        assert not terminations[agent] and not truncations[agent]
    assert env.metadata["render_fps"] == 10
    normalized = hdca_mj.pettingzoo.parallel_env(n_robots=1, normalized_actions=True)
    np.testing.assert_array_equal(normalized.action_space("courier0").low, [-1.0] * 3)
    np.testing.assert_array_equal(normalized.action_space("courier0").high, [1.0] * 3)


def test_the_top_camera_at_the_control_rate(opengl):
    env = hdca_mj.pettingzoo.parallel_env(n_robots=2, start="I12", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    np.testing.assert_array_equal(frame, env.dm_env.physics.render(480, 640, camera_id="top"))
    assert env.metadata["render_fps"] == 10
    fast = hdca_mj.pettingzoo.parallel_env(n_robots=1, control_timestep=0.05)
    assert fast.metadata["render_fps"] == 20 and env.metadata["render_fps"] == 10
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert hdca_mj.pettingzoo.parallel_env(n_robots=1).render() is None


def test_an_environment_is_freed_when_dropped():
    import gc
    import weakref
    env = hdca_mj.pettingzoo.parallel_env(n_robots=1)
    env.observation_space("courier0"), env.action_space("courier0")
    ref = weakref.ref(env)
    del env
    gc.collect()
    assert ref() is None       # the spaces' caches do not keep it (and its model) alive


def test_seeded_resets_draw_as_the_gym_adapter():
    env = hdca_mj.pettingzoo.parallel_env(n_robots=2, start="random")
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    c, _ = env.reset(seed=4)
    np.testing.assert_array_equal(a["courier1"]["pose"], b["courier1"]["pose"])
    assert not np.allclose(a["courier0"]["pose"], c["courier0"]["pose"])
    gym = pytest.importorskip("hdca_mj.gym")
    pytest.importorskip("shimmy", reason="the gym extra is not installed")
    g, _ = gym.make("courier-errands", start="random", n_robots=2).reset(seed=3)
    for k, agent in enumerate(env.possible_agents):
        np.testing.assert_array_equal(a[agent]["pose"], g["pose"][k])


def test_bad_arguments_are_one_line_value_errors():
    def one_line(call, match):
        with pytest.raises(ValueError, match=match) as info:
            call()
        assert "\n" not in str(info.value)
        return str(info.value)

    message = one_line(lambda: hdca_mj.pettingzoo.parallel_env(render_mode="human"),
                       "render_mode 'human': valid choices are None, 'rgb_array'")
    one_line(lambda: hdca_mj.pettingzoo.parallel_env(n_robots=4),
             "n_robots 4: valid choices are 1, 2, 3")
    one_line(lambda: hdca_mj.pettingzoo.parallel_env(start="I99"), "start 'I99': valid")
    one_line(lambda: hdca_mj.pettingzoo.parallel_env(speed=2), "task kwarg 'speed'")
    env = hdca_mj.pettingzoo.parallel_env(n_robots=2, start="I12")
    valid = "valid choices are 'courier0', 'courier1'"
    one_line(lambda: env.observation_space("courier2"), f"agent 'courier2': {valid}")
    one_line(lambda: env.action_space(0), f"agent 0: {valid}")
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({"courier0": np.zeros(3), "courier1": np.zeros(3)})
    env.reset(seed=0)
    one_line(lambda: env.step({"robot0": np.zeros(3)}), f"agent 'robot0': {valid}")
    one_line(lambda: env.step({"courier0": np.zeros(3)}), "none for 'courier1'")
    one_line(lambda: env.step({"courier0": np.zeros(2), "courier1": np.zeros(3)}),
             "action of courier0 .*expected shape \\(3,\\)")
    one_line(lambda: env.step({"courier0": "fast", "courier1": np.zeros(3)}),
             "action of courier0")
    one_line(lambda: hdca_mj.pettingzoo.HDCAPolicies(env, {"courier3": "AR"}),
             f"agent 'courier3': {valid}")
    one_line(lambda: hdca_mj.pettingzoo.HDCAPolicies(env, ["AR"]),
             "the environment has 2 courier")
    one_line(lambda: hdca_mj.pettingzoo.HDCAPolicies(object(), "AR"),
             "expected a CourierErrandsParallelEnv")
    one_line(lambda: hdca_mj.pettingzoo.HDCAPolicies(env, {"courier0": "AL"}),
             "agent AL learns")
    assert "'rgb_array'" in message


def test_without_the_extra_it_says_how_to_install(monkeypatch):
    monkeypatch.setattr(adapter, "_ParallelEnv", object)
    with pytest.raises(ImportError, match=r'pip install "hdca-mujoco\[pettingzoo\]"'):
        hdca_mj.pettingzoo.parallel_env()


def test_policies_check_their_observations():
    env = hdca_mj.pettingzoo.parallel_env(n_robots=2, start="I12", start_yaw=0.0)
    hdca = hdca_mj.pettingzoo.HDCAPolicies(env, {"courier1": "AR"})
    with pytest.raises(ValueError, match="not been reset"):
        hdca({})
    obs, _ = env.reset(seed=0)
    first = hdca(obs)
    assert set(first) == {"courier1"}
    np.testing.assert_array_equal(hdca(obs)["courier1"], first["courier1"])  # not stepped twice
    assert hdca.agents["courier1"].time == 0.0 and len(hdca.agents["courier1"].trace()["time"]) == 1
    later, *_ = env.step(dict(first, courier0=np.zeros(3)))
    with pytest.raises(ValueError, match="not the environment's current ones"):
        hdca(obs)
    assert set(hdca(later)) == {"courier1"}


def play(env, hdca, others=None, seed=0):
    """One episode: `hdca` drives its couriers, `others(agent, obs)` (default: at rest) the
    rest. Returns per agent (return, steps, how it ended), and every step's full poses."""
    obs, _ = env.reset(seed=seed)
    returns = dict.fromkeys(env.possible_agents, 0.0)
    steps = dict.fromkeys(env.possible_agents, 0)
    ended = {}
    poses = []
    while env.agents:
        actions = hdca(obs)
        for agent in env.agents:
            if agent not in actions:
                actions[agent] = (np.zeros(3) if others is None else others(agent, obs[agent]))
        obs, rewards, terminations, truncations, infos = env.step(actions)
        poses.append(env.dm_timestep.observation["pose"].copy())
        assert set(obs) == set(rewards) == set(terminations) == set(truncations) == set(infos)
        for agent in rewards:
            returns[agent] += rewards[agent]
            steps[agent] += 1
            assert env.observation_space(agent).contains(obs[agent])
            if terminations[agent] or truncations[agent]:
                ended[agent] = "terminated" if terminations[agent] else "truncated"
                assert agent not in env.agents
                assert infos[agent]["errands_done"] == (N_ERRANDS if terminations[agent]
                                                        else infos[agent]["errands_done"])
            else:
                assert agent in env.agents
    hdca(obs)
    return returns, steps, ended, np.array(poses)


class AtRest:
    """A user's controller as `rollout.rollout` takes one: it stands still."""
    finished = True

    def step(self, observation):
        return np.zeros(3)


@pytest.mark.slow
def test_a_finished_courier_leaves_and_the_others_go_on():
    # courier0 (AR) finishes and leaves the floor; courier1, yours, at rest (placed 0.8 m
    # east of I12, in AR's way), runs to the 120 s limit. Until courier0 finishes the run is
    # rollout.rollout's with the same two
    env = hdca_mj.pettingzoo.parallel_env(n_robots=2, start="I12", start_yaw=0.0,
                                          time_limit=120.0)
    hdca = hdca_mj.pettingzoo.HDCAPolicies(env, {"courier0": "AR"})
    returns, steps, ended, poses = play(env, hdca)
    record = hdca.records()["courier0"]
    domain = load_domain(None)
    dm_env = rollout.make_env("I12", 2, start_yaw=0.0, domain=domain)
    ar = rollout.make_agent(domain, "AR", dm_env.physics.world_map())
    rollout.rollout(dm_env, [ar, AtRest()])
    assert record["finished"] and record["completion_time_s"] == ar.finish_time
    assert record["tasks"] == ar.tasks_record()
    finish = round(ar.finish_time / 0.1)
    assert ended == {"courier0": "terminated", "courier1": "truncated"}
    assert steps == {"courier0": finish, "courier1": 1200}
    assert returns["courier0"] == pytest.approx(N_ERRANDS * hdca_mj.pettingzoo.ERRAND_BONUS
                                                - hdca_mj.pettingzoo.TIME_COST_PER_S
                                                * ar.finish_time)
    assert returns["courier1"] == pytest.approx(-hdca_mj.pettingzoo.TIME_COST_PER_S * 120.0)
    after = poses[finish + 1:, 0, :2]   # the finished courier is parked off the floor
    assert np.all(np.hypot(after[:, 0], after[:, 1]) > 40.0)
    np.testing.assert_allclose(poses[:, 1, :2], [[12.8, 12.0]] * 1200, atol=0.01)
    with pytest.raises(RuntimeError, match="call env.reset"):
        env.step({})


@pytest.mark.slow
def test_one_hdca_courier_runs_as_hdca_mj_rollout():
    env = hdca_mj.pettingzoo.parallel_env(n_robots=1, start="I12", start_yaw=0.0)
    hdca = hdca_mj.pettingzoo.HDCAPolicies(env, "AR")
    returns, steps, ended, _ = play(env, hdca)
    record = hdca.records()["courier0"]
    reference, _ = rollout.run_errands(load_domain(None), "AR", "I12")
    assert reference.record["status"] == "completed"
    assert record["completion_time_s"] == reference.record["completion_time_s"]
    assert record["tasks"] == reference.record["tasks"]
    assert ended == {"courier0": "terminated"} and steps["courier0"] == 666
    assert returns["courier0"] == pytest.approx(4.0 - 6.66)


@pytest.mark.slow
def test_several_hdca_couriers_run_as_rollout_rollout():
    kinds = ["AR", "ANR", "ANBI"]
    env = hdca_mj.pettingzoo.parallel_env(n_robots=3, start="I12", start_yaw=0.5)
    hdca = hdca_mj.pettingzoo.HDCAPolicies(env, kinds)
    _, steps, ended, _ = play(env, hdca)
    records = hdca.records()
    domain = load_domain(None)
    # rollout.rollout keeps a finished courier on the floor (it drives back to its start);
    # the parallel env takes a courier whose errands are done off it: the runs agree until
    # the first courier is done
    reference = rollout.run_together(domain, kinds, "I12", start_yaw=0.5)
    first = min(r.record["tasks"][-1]["time"] for r in reference)
    for k, agent in enumerate(env.possible_agents):
        expected = reference[k].record
        assert expected["status"] == "completed", expected["reason"]
        assert records[agent]["agent"] == kinds[k]
        assert records[agent]["finished"] or ended[agent] == "terminated"
        assert ended[agent] == "terminated"
        before = [t for t in expected["tasks"] if t["time"] <= first]
        assert records[agent]["tasks"][:len(before)] == before


@pytest.mark.slow
def test_normalized_actions_run_as_hdca_mj_policy():
    # the policies convert the agents' wheel speeds as hdca_mj.policy does (the normalised
    # run is not the physical one to the tick: the conversion rounds)
    env = hdca_mj.pettingzoo.parallel_env(n_robots=1, start="I12", start_yaw=0.0,
                                          normalized_actions=True)
    hdca = hdca_mj.pettingzoo.HDCAPolicies(env, "AR")
    play(env, hdca)
    dm_env = hdca_mj.suite.load("courier", "errands", task_kwargs={
        "start": "I12", "start_yaw": 0.0, "normalized_actions": True})
    policy = hdca_mj.policy(None, "AR", dm_env)
    ts = dm_env.reset()
    while True:
        action = policy(ts)
        if ts.last():
            break
        ts = dm_env.step(action)
    assert hdca.records()["courier0"] == policy.records()[0]
