"""hdca_mj.gym: the suite through Shimmy passes Gymnasium's environment checker."""
import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="the gym extra is not installed")
pytest.importorskip("shimmy", reason="the gym extra is not installed")

import hdca_mj.gym  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402


@pytest.mark.parametrize("kwargs", [{"start": "I12"},
                                    {"start": "random", "n_robots": 2,
                                     "normalized_actions": True}])
def test_check_env_passes(kwargs):
    env = hdca_mj.gym.make("office-errands", render_mode="rgb_array", **kwargs)
    check_env(env, skip_render_check=False)
    env.close()


def test_seeded_resets_and_the_top_camera():
    env = hdca_mj.gym.make("office-errands", start="random", render_mode="rgb_array")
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
    assert env.observation_space.contains(obs) and 0.0 <= reward <= 1.0


def test_registered_id_and_bad_id():
    env = gymnasium.make("hdca_mj/office-errands-v0", start="I00")
    assert env.reset(seed=0)[0]["pose"].shape == (1, 3)
    with pytest.raises(ValueError, match="office-errands"):
        hdca_mj.gym.make("office-chores")
