"""The rollout's fast paths against what `env.step` gives: the same observations (keys,
order, shapes, dtypes, bit patterns) at every tick of a whole run, and the same record."""
from __future__ import annotations

import numpy as np
import pytest

from hdca_mj import rollout
from hdca_mj.agent.domain import load_domain


class _Keeping:
    """The agent, saying it may keep observation arrays: the rollout's plain path."""

    def __init__(self, agent):
        self.agent = agent

    def __getattr__(self, name):
        if name == "keeps_observation":
            return True
        return getattr(self.agent, name)

    def step(self, observation):
        return self.agent.step(observation)


def _run(start, keep_arrays: bool):
    domain = load_domain()
    env = rollout.make_env(start, 1, 120.0, control_timestep=domain.param("cognition", "dt"))
    agent = rollout.make_agent(domain, "AR", env.physics.world_map())
    seen, dicts = [], []

    def record(env_, timestep, agents):
        obs = timestep.observation
        dicts.append(obs)
        seen.append([(key, value.shape, value.dtype, value.copy()) for key, value in obs.items()])

    outcome = rollout.rollout(env, [_Keeping(agent) if keep_arrays else agent], on_step=record)
    return env, rollout.run_record(agent, start, outcome), agent.trace(), seen, dicts


@pytest.mark.parametrize("start", ["I12"])
def test_reused_observation_is_env_steps_to_the_bit(start):
    env_a, record_a, trace_a, plain, plain_dicts = _run(start, keep_arrays=True)
    env_b, record_b, trace_b, reused, reused_dicts = _run(start, keep_arrays=False)
    # The plain path: a fresh dict of fresh arrays each tick; the fast one: one dict, reused.
    assert len({id(d) for d in plain_dicts}) == len(plain_dicts)
    assert all(d is reused_dicts[0] for d in reused_dicts)
    assert not env_a.task.reusing_observation and not env_b.task.reusing_observation
    assert len(plain) == len(reused) > 600
    for tick, (a, b) in enumerate(zip(plain, reused)):
        assert [(k, s, d) for k, s, d, _ in a] == [(k, s, d) for k, s, d, _ in b], tick
        for (key, _, _, x), (_, _, _, y) in zip(a, b):
            assert np.array_equal(x.view(np.uint64), y.view(np.uint64)), (tick, key)
    assert record_a == record_b
    for key in ("time", "values", "mode", "position"):
        assert np.array_equal(trace_a[key], trace_b[key])


def test_reuse_only_where_the_compiled_observation_serves():
    one = rollout.make_env("I12", 1)
    assert one.task.reuse_observation(True)
    first = one.reset().observation
    assert one.step(np.zeros(3)).observation is first
    assert not one.task.reuse_observation(False)
    assert one.step(np.zeros(3)).observation is not first
    assert not rollout.make_env("I12", 2).task.reuse_observation(True)     # couriers: Python


def test_hebbian_route_training_is_the_same_with_the_reused_observation():
    """The Hebbian route drive (section 4.1's training; `HebbianRouteTrainer` keeps no
    observation array) learns the same sigma, to the bit, in the same time."""
    from hdca_mj.agent.hebbian_route import HebbianRouteTrainer
    from hdca_mj.harness import spec, training

    exp = spec.load_experiment("hebbian")
    learned = []
    for keeps in (True, False):
        HebbianRouteTrainer.keeps_observation = keeps
        try:
            learned.append(training.train(exp))
        finally:
            HebbianRouteTrainer.keeps_observation = False
    plain, reused = learned
    assert np.array(plain["sigma"]).tobytes() == np.array(reused["sigma"]).tobytes()
    assert plain == reused          # (the route time, the co-active steps, the hashes too)


def test_reused_observation_on_the_python_path():
    """Boxes the compiled observation does not serve (as rotated ones: `Boxes.tuples` None)
    take the Python observation; reused, it is copied into the kept array, to the bit."""
    envs = []
    for reuse in (False, True):
        env = rollout.make_env("I12", 1)
        env.physics.boxes.tuples = None              # the Python path
        assert env.task.reuse_observation(reuse) is reuse
        envs.append(env)
    fresh, kept = (e.reset().observation for e in envs)
    rng = np.random.default_rng(4)
    for tick in range(40):
        action = np.array([*rng.uniform(-10.0, 20.0, 2), 0.0])
        fresh = envs[0].step(action).observation
        kept_now = envs[1].step(action).observation
        assert kept_now is kept
        assert list(fresh) == list(kept)
        for key in fresh:
            assert np.array_equal(fresh[key].view(np.uint64), kept[key].view(np.uint64)), (
                tick, key)
