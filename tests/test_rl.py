"""The PPO smoke test: stable-baselines3 trains on the Gymnasium environment as it is,
headless (`make test-rl`: the rl extra, `pytest -m rl`; skipped where torch or SB3 is absent).

torch is the rl extra's CPU build (torch==2.13.0): it has no triton, so the segfault met with
the default (CUDA) torch on a headless machine (MuJoCo's EGL context made first, then
torch._dynamo importing triton) cannot happen; the test renders a frame with EGL before PPO
imports torch's compiler stack, the order that crashed."""
import math

import numpy as np
import pytest

pytestmark = [pytest.mark.rl, pytest.mark.slow]

torch = pytest.importorskip("torch", reason="the rl extra (make test-rl)")
sb3 = pytest.importorskip("stable_baselines3", reason="the rl extra (make test-rl)")
gymnasium = pytest.importorskip("gymnasium", reason="the gym extra")

EPISODE_S = 20.0        # s: a 200-step episode (control step 0.1 s)
STEPS = 1024            # PPO steps per model: 4 rollouts of 256, 5 episodes


def _env():
    return gymnasium.make("hdca_mj.gym:hdca_mj/courier-errands-v0", start="I12",
                          time_limit=EPISODE_S, normalized_actions=True,
                          render_mode="rgb_array")


def _train(seed: int):
    from stable_baselines3 import PPO
    env = _env()
    model = PPO("MultiInputPolicy", env, n_steps=256, batch_size=64, n_epochs=2, seed=seed,
                device="cpu", verbose=0)
    model.learn(total_timesteps=STEPS)
    losses = {k: v for k, v in model.logger.name_to_value.items() if "loss" in k}
    episodes = [dict(e) for e in model.ep_info_buffer]
    params = torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach().clone()
    env.close()
    return losses, episodes, params


def test_ppo_trains_headless_with_finite_losses_recorded_returns_and_a_seed():
    from stable_baselines3.common.env_checker import check_env
    from hdca_mj.gym import ERRAND_BONUS, TIME_COST_PER_S
    env = _env()
    check_env(env.unwrapped, warn=False)
    env.reset(seed=0)
    frame = env.render()                   # the EGL context first, then torch's compiler
    assert frame.shape == (480, 640, 3) and frame.any()
    env.close()
    import torch._dynamo  # noqa: F401  (what imported triton in the CUDA build)

    losses, episodes, params = _train(seed=0)
    assert {"train/value_loss", "train/policy_gradient_loss", "train/entropy_loss"} <= \
        set(losses)
    assert all(math.isfinite(float(v)) for v in losses.values()), losses
    assert torch.isfinite(params).all()
    # Every episode truncated at EPISODE_S (a policy this young finishes no errand run), its
    # return the time cost plus at most every errand's bonus.
    assert len(episodes) >= 4
    steps = round(EPISODE_S / 0.1)
    for e in episodes:
        assert e["l"] == steps
        assert -TIME_COST_PER_S * EPISODE_S - 1e-6 <= e["r"] <= 4 * ERRAND_BONUS
    # The same seed, the same training: the same policy and returns.
    again_losses, again_episodes, again_params = _train(seed=0)
    assert torch.equal(params, again_params)
    assert [e["r"] for e in episodes] == [e["r"] for e in again_episodes]
    assert again_losses == losses
    assert np.isfinite([e["r"] for e in episodes]).all()
