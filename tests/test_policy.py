"""hdca_mj.policy: the HDCA agents in a loop of one's own, with the suite's defaults."""
import numpy as np
import pytest

import hdca_mj
from hdca_mj import rollout, suite
from hdca_mj.agent.domain import load_domain


@pytest.fixture(scope="module")
def domain():
    return load_domain()


def run_loop(env, policy):
    """The user's loop: the policy sees every time step, the last one too."""
    ts = env.reset()
    steps = 0
    while True:
        action = policy(ts)
        if ts.last():
            return steps
        ts = env.step(action)
        steps += 1


def test_the_suite_default_control_step_is_the_domain_cognitive_step(domain):
    env = suite.load("courier", "errands")
    assert env.control_timestep() == pytest.approx(domain.param("cognition", "dt"))
    assert suite.courier.DEFAULT_CONTROL_TIMESTEP == domain.param("cognition", "dt")


@pytest.mark.slow
def test_policy_in_a_user_loop_does_what_a_rollout_does(domain):
    """With the suite's defaults (terminate_when_done: the episode ends on the step of the last
    service), the agent still records its last completion; a second episode (FIRST) resets."""
    env = suite.load("courier", "errands", task_kwargs={"start": "I12", "start_yaw": 0.0})
    policy = hdca_mj.policy(domain, "AR", env)
    expected = rollout.run_errands(domain, "AR", "I12")[0].record
    for _ in range(2):
        run_loop(env, policy)
        (rec,) = policy.records()
        assert policy.finished and rec["finished"]
        assert rec["sequence"] == expected["sequence"]
        assert [t["time"] for t in rec["tasks"]] == [t["time"] for t in expected["tasks"]]
        assert rec["completion_time_s"] == pytest.approx(expected["completion_time_s"])
        assert policy.traces()[0]["time"][-1] == rec["completion_time_s"]


@pytest.mark.slow
def test_several_couriers_and_normalised_actions(domain):
    env = suite.load("courier", "errands", task_kwargs={
        "start": "I12", "start_yaw": 0.0, "n_robots": 2, "normalized_actions": True})
    policy = hdca_mj.policy(domain, ["AR", "ANR"], env)
    ts = env.reset()
    action = policy(ts)
    assert action.shape == (6,) and np.all(np.abs(action) <= 1.0)
    run_loop(env, policy)
    ar, anr = policy.records()
    assert ar["sequence"] == rollout.run_errands(domain, "AR", "I12")[0].record["sequence"]
    assert "GetPensFromSC" in anr["sequence"] and "GetPensFromSC" not in ar["sequence"]
    assert all(len(line.split(";")) == 2 for line in policy.status())


@pytest.mark.parametrize("task_kwargs,kinds,words", [
    ({"control_timestep": 0.05}, "AR", ("control_timestep 0.05", "cognition.dt 0.1")),
    ({"n_robots": 2}, "AR", ("2 courier", "one agent kind per courier")),
])
def test_policy_refuses_a_mismatched_environment(domain, task_kwargs, kinds, words):
    env = suite.load("courier", "errands", task_kwargs=task_kwargs)
    with pytest.raises(ValueError) as info:
        hdca_mj.policy(domain, kinds, env)
    message = str(info.value)
    assert "\n" not in message and all(w in message for w in words), message


def test_rollouts_refuse_a_mismatched_control_step(domain):
    with pytest.raises(ValueError, match="cognition.dt 0.1"):
        rollout.make_env("I12", control_timestep=0.05, domain=domain)
    env = rollout.make_env("I12", control_timestep=0.05)
    with pytest.raises(ValueError, match="control_timestep 0.05 s"):
        rollout.run_errands(domain, "AR", "I12", env=env)
    assert rollout.make_env("I12").control_timestep() == pytest.approx(0.1)


def test_package_exports():
    assert callable(hdca_mj.policy) and hdca_mj.suite.load
    for name in hdca_mj.__all__:
        assert getattr(hdca_mj, name) is not None, name
    with pytest.raises(AttributeError):
        hdca_mj.nothing_here  # noqa: B018


def test_a_learning_kind_without_coefficients_is_one_line_saying_how_to_get_them(domain):
    """The policy never trains (adapters know no experiments): AL given nothing is an error
    naming AL and the ways to get its coefficients; given them (one set or per kind) it runs."""
    env = suite.load("courier", "errands", task_kwargs={"start": "I12", "start_yaw": 0.0,
                                                       "n_robots": 2})
    with pytest.raises(ValueError) as info:
        hdca_mj.policy(domain, ["AR", "AL"], env)
    message = str(info.value)
    assert "\n" not in message and "AL" in message, message
    assert "hdca train" in message and "hdca_mj.harness.train" in message, message
    from hdca_mj.agent.learning import learned_dict
    learned = learned_dict(domain, domain.coefficients.copy(), ["hebbian", "bi"], {})
    for given in (learned, {"AL": learned}):
        policy = hdca_mj.policy(domain, ["AR", "AL"], env, given)
        assert [a.kind.name for a in policy.agents] == ["AR", "AL"]
    with pytest.raises(ValueError, match="XX"):
        hdca_mj.policy(domain, ["AR", "AL"], env, {"XX": learned})
