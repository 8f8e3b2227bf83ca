"""hdca_mj.gym: the suite as a Gymnasium environment an RL library can use as is: it passes
Gymnasium's checker, its observations lie in bounded float32 spaces, its return is highest
for doing the errands soonest, it renders at the control rate, its ids are registered, and
an HDCA agent drives it as a Gymnasium-side policy."""
import os
import subprocess
import sys

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="the gym extra is not installed")
pytest.importorskip("shimmy", reason="the gym extra is not installed")

import hdca_mj.gym  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402
from hdca_mj import rollout  # noqa: E402
from hdca_mj.agent.domain import load_domain  # noqa: E402

N_ERRANDS = 4     # the office's errands


@pytest.mark.parametrize("kwargs", [{"start": "I12"},
                                    {"start": "random", "n_robots": 2,
                                     "normalized_actions": True},
                                    {"start": "I00", "events": [
                                        {"type": "hallway_blocked", "hallway": ["I00", "I01"],
                                         "from": 0.0, "until": 40.0},
                                        {"type": "target_closed", "target": "payroll",
                                         "until": 45.0}]}])
def test_check_env_passes(kwargs):
    env = hdca_mj.gym.make("courier-errands", render_mode="rgb_array", **kwargs)
    check_env(env, skip_render_check=False)
    for space in env.observation_space.values():
        assert space.dtype == np.float32
    env.close()


def test_bounded_spaces():
    space = hdca_mj.gym.make("courier-errands", start="I12").observation_space
    for key in ("serviced", "errands_done", "free_distance"):
        assert (space[key].low == 0.0).all() and (space[key].high == 1.0).all(), key
    pose = space["pose"]
    np.testing.assert_array_equal(pose.low, np.float32([[-1.0, -1.0, -np.pi]]))
    np.testing.assert_array_equal(pose.high, np.float32([[19.0, 19.0, np.pi]]))
    assert space["time"].low[0] == 0.0 and space["time"].high[0] == 150.0
    for key in ("target_offset", "obstacle_offset", "carrying"):
        assert np.isfinite(space[key].low).all() and np.isfinite(space[key].high).all(), key
    unbounded = {key for key, box in space.items() if not box.is_bounded()}
    assert unbounded == {"wheel_speed"}


def test_render_fps_is_the_control_rate():
    env = hdca_mj.gym.make("courier-errands", start="I12")
    assert env.metadata["render_fps"] == 10 and env.unwrapped.dt == pytest.approx(0.1)
    fast = hdca_mj.gym.make("courier-errands", start="I12", control_timestep=0.05)
    assert fast.metadata["render_fps"] == 20
    assert env.metadata["render_fps"] == 10          # metadata per instance, not shared
    assert type(env).metadata["render_fps"] == 10


def test_seeded_resets_and_the_top_camera():
    env = hdca_mj.gym.make("courier-errands", start="random", render_mode="rgb_array")
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    c, _ = env.reset(seed=4)
    np.testing.assert_array_equal(a["pose"], b["pose"])
    assert not np.allclose(a["pose"], c["pose"])
    frame = env.render()
    assert frame.shape == (480, 640, 3)
    top = env.unwrapped._env.physics.render(480, 640, camera_id="top")  # pylint: disable=protected-access
    np.testing.assert_array_equal(frame, top)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    # no errand done: the step costs its time
    assert reward == pytest.approx(-hdca_mj.gym.TIME_COST_PER_S * 0.1)
    assert info["errands_fraction"] == 0.0 and not terminated and not truncated


def test_seeded_episodes_repeat():
    env = hdca_mj.gym.make("courier-errands", start="random")
    actions = np.random.default_rng(0).uniform(env.action_space.low, env.action_space.high,
                                               (30,) + env.action_space.shape)

    def episode():
        obs, _ = env.reset(seed=11)
        out = [obs["pose"].copy()]
        for a in actions:
            obs, reward, *_ = env.step(a)
            out.append(np.append(obs["pose"].ravel(), reward))
        return out

    for x, y in zip(episode(), episode()):
        np.testing.assert_array_equal(x, y)


def run(env, policy, seed=0, idle_after=None):
    """One episode with `policy`; with `idle_after`, zero actions once that many errands
    are done. Returns (return, steps, terminated, truncated, observations in space)."""
    obs, _ = env.reset(seed=seed)
    ret, steps, inside = 0.0, 0, env.observation_space.contains(obs)
    while True:
        action = policy(obs)
        if idle_after is not None and obs["errands_done"].sum() >= idle_after:
            action = np.zeros_like(action)
        obs, reward, terminated, truncated, _ = env.step(action)
        ret += reward
        steps += 1
        inside = inside and env.observation_space.contains(obs)
        if terminated or truncated:
            policy(obs)
            return ret, steps, terminated, truncated, inside


@pytest.fixture(scope="module")
def ar_env():
    env = hdca_mj.gym.make("courier-errands", start="I12", start_yaw=0.0)
    return env, hdca_mj.gym.HDCAGymPolicy(env, "AR")


@pytest.mark.slow
def test_ar_episode_matches_run_errands_and_stays_in_the_spaces(ar_env):
    env, policy = ar_env
    ret, steps, terminated, truncated, inside = run(env, policy)
    assert terminated and not truncated and inside
    record = policy.records()[0]
    reference, _ = rollout.run_errands(load_domain(None), "AR", "I12")
    assert reference.record["status"] == "completed"
    assert record["completion_time_s"] == reference.record["completion_time_s"]
    assert record["sequence"] == reference.record["sequence"]
    assert steps == round(record["completion_time_s"] / 0.1)
    assert ret == pytest.approx(N_ERRANDS * hdca_mj.gym.ERRAND_BONUS
                                - hdca_mj.gym.TIME_COST_PER_S * record["completion_time_s"])


@pytest.mark.slow
def test_finishing_pays_more_than_stopping_before_the_last_errand(ar_env):
    env, policy = ar_env
    finished, steps, terminated, _, _ = run(env, policy)
    idled, idle_steps, idle_terminated, idle_truncated, inside = run(
        env, policy, idle_after=N_ERRANDS - 1)
    assert terminated and not idle_terminated and idle_truncated and inside
    assert idle_steps == 1500 and steps < idle_steps
    assert idled == pytest.approx((N_ERRANDS - 1) * hdca_mj.gym.ERRAND_BONUS
                                  - hdca_mj.gym.TIME_COST_PER_S * 150.0)
    assert finished > idled


@pytest.mark.slow
def test_a_faster_finisher_has_the_higher_return():
    results = []
    for start in ("I12", "I00"):
        env = hdca_mj.gym.make("courier-errands", start=start, start_yaw=0.0)
        policy = hdca_mj.gym.HDCAGymPolicy(env, "AR")
        ret, _, terminated, _, _ = run(env, policy)
        assert terminated
        results.append((policy.records()[0]["completion_time_s"], ret))
    (t1, r1), (t2, r2) = sorted(results)
    assert t1 < t2 and r1 > r2


def test_policy_checks_its_observation(ar_env):
    env, policy = ar_env
    obs, _ = env.reset(seed=0)
    policy(obs)
    later, *_ = env.step(np.zeros(env.action_space.shape))
    with pytest.raises(ValueError, match="not the environment's current observation"):
        policy(obs)
    with pytest.raises(ValueError, match="CourierErrandsEnv"):
        hdca_mj.gym.HDCAGymPolicy(gymnasium.make("CartPole-v1"), "AR")


def test_registered_ids_and_bad_id():
    hdca_mj.gym.register()                 # again: nothing changes
    spec = gymnasium.spec("hdca_mj/courier-errands-v0")
    assert spec.entry_point == "hdca_mj.adapters.gym:make"
    env = gymnasium.make("hdca_mj/courier-errands-v0", start="I00", world="office")
    assert env.reset(seed=0)[0]["pose"].shape == (1, 3)
    old = gymnasium.make("hdca_mj/office-errands-v0", start="I00")
    assert old.observation_space == env.observation_space
    assert old.unwrapped.metadata["render_fps"] == 10
    with pytest.raises(ValueError, match="courier-errands"):
        hdca_mj.gym.make("office-chores")
    with pytest.raises(ValueError, match=r"render_mode 'human3d': valid choices are None, "
                       r"'human', 'rgb_array'"):
        hdca_mj.gym.make("office-errands", render_mode="human3d")


@pytest.mark.slow
def test_module_prefix_makes_without_importing_hdca_mj_gym():
    """Gymnasium 1.x loads no plugin entry points; "hdca_mj.gym:ID" imports the module."""
    code = ("import gymnasium\n"
            "assert 'hdca_mj/courier-errands-v0' not in gymnasium.registry\n"
            "env = gymnasium.make('hdca_mj.gym:hdca_mj/courier-errands-v0', start='I12')\n"
            "print(env.reset(seed=0)[0]['pose'].dtype)\n")
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True, timeout=300)
    assert out.stdout.strip() == "float32"
