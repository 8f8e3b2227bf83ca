"""The agent alone, in a MuJoCo-free kinematic stand-in of the office (same observations)."""
import numpy as np
import pytest

from hdca_mj.agent import HDCAAgent, load_domain
from hdca_mj.agent.automaton import FINISHED
from kinematic_office import KinematicOffice

PENS = {"GetPensFromSC", "GetPensFromAO"}


@pytest.fixture(scope="module")
def world_map():
    from hdca_mj.suite import courier
    physics = courier.Physics.from_xml_string(*courier.get_model_and_assets(1))
    return physics.world_map()


def run(domain, kind, world_map, start, interrupt_at=None, t_max=150.0):
    world = KinematicOffice(world_map, world_map["intersections"][start],
                            control_timestep=domain.param("cognition", "dt"))
    agent = HDCAAgent(domain, domain.agent(kind), world_map)
    obs = world.observation()
    while not agent.finished and world.time < t_max:
        if interrupt_at is not None and abs(world.time - interrupt_at) < 1e-9:
            agent.interrupt()
        obs = world.step(agent.step(obs))
    return agent, world


@pytest.mark.slow
@pytest.mark.parametrize("start", ["I12"])     # every start: the closed loop (test_closed_loop)
def test_ar_and_anr_alone(world_map, start):
    domain = load_domain()
    ar, _ = run(domain, "AR", world_map, start)
    anr, _ = run(domain, "ANR", world_map, start)
    ar_tasks = {n for n, _ in ar.completed}
    assert ar.finished and ar_tasks & PENS == {"GetPensFromAO"}
    assert {"MailLetter", "RetrieveCheck", "GetChild"} <= ar_tasks
    assert {n for n, _ in anr.completed} == set(domain.tasks)
    assert ar.finish_time < anr.finish_time


@pytest.mark.slow
def test_completion_resets_and_every_transition_is_recorded(world_map):
    domain = load_domain()
    agent, _ = run(domain, "ANR", world_map, "I12")
    assert agent.mode == FINISHED
    assert np.all(agent.state.intentions <= 0) and np.all(agent.state.beliefs == 10)
    causes = [t.cause for t in agent.transitions]
    assert causes[0] == "start" and causes.count("completed") == len(domain.tasks)
    times = [t.time for t in agent.transitions]
    assert times == sorted(times)
    # Trace: every element at every tick, activations in range.
    trace = agent.trace()
    assert trace["values"].shape == (len(trace["time"]), len(trace["names"]))
    assert np.all(np.abs(trace["values"]) <= 10.0)


@pytest.mark.slow
def test_interruption_forces_deliberation(world_map):
    domain = load_domain()
    agent, _ = run(domain, "ANR", world_map, "I12", interrupt_at=5.0)
    interrupted = [t for t in agent.transitions if t.cause == "interrupted"]
    assert len(interrupted) == 1 and interrupted[0].deliberated
    assert interrupted[0].time == pytest.approx(5.0, abs=0.11)
    assert agent.finished


@pytest.mark.slow
def test_reactive_agents_never_deliberate(world_map):
    domain = load_domain()
    agent, _ = run(domain, "ANH", world_map, "I12", interrupt_at=5.0)
    assert not any(t.deliberated for t in agent.transitions)
    assert agent.finished


def test_guards_on_their_own():
    """The completed guard (serviced > 0.5, not yet believed done) and the continuous guard
    (dropped, overtaken; a NaN intention is no maximum, as NumPy's)."""
    from hdca_mj.agent import automaton
    done = np.array([10.0, -10.0, -10.0])
    assert automaton.completed_guard(np.array([1.0, 0.0, 0.0]), done, 1).tolist() == []
    assert automaton.completed_guard(np.array([1.0, 0.7, 0.5]), done, 1).tolist() == [1]
    assert automaton.completed_guard(np.array([1.0, np.nan, 1.0]), done, 1).tolist() == [2]
    assert automaton.completed_guard(np.array([0.0, 0.0, 0.0]), -done, 0).tolist() == []
    remaining = np.array([1, 2])
    assert automaton.continuous_guard(np.array([0.0, 3.0, 2.0]), 1, remaining) is None
    assert automaton.continuous_guard(np.array([9.0, 0.0, 2.0]), 1, remaining) == "dropped"
    assert automaton.continuous_guard(np.array([9.0, 3.0, 3.5]), 1, remaining) == "overtaken"
    assert automaton.continuous_guard(np.array([9.0, 3.0, 3.0]), 1, remaining) is None
    assert automaton.continuous_guard(np.array([0.0, 3.0, np.nan]), 1, remaining) is None
    assert automaton.continuous_guard(np.array([0.0, 3.0, 4.0, np.nan]), 1,
                                      np.array([1, 2, 3])) is None


def test_packed_state_values_follow_every_array():
    """`CognitiveState.values` reads the initial state's buffer in one call; after an array
    is replaced (not written in place) it reads the arrays one by one."""
    from hdca_mj.agent import cognition, load_domain
    state = cognition.CognitiveState.initial(load_domain())

    def by_array(s):
        return np.concatenate([s.intentions, s.desires, s.beliefs, s.beliefs_bar,
                               s.ground]).tolist()
    state.intentions[0] = 3.5
    state.ground[-1] = 1.25
    state.set_done(1)
    assert state.values() == by_array(state)
    state.desires = state.desires + 1.0
    assert state.values() == by_array(state)
    assert state.copy().values() == by_array(state)


def test_graded_ground_agent_settles_at_its_start_then_chooses():
    """The graded_ground switch on: no task is chosen before settle_time, the courier stands
    still meanwhile; a demonstrator (graded_learning) adds to its links at each deliberation."""
    from hdca_mj import rollout as _rollout
    on = load_domain(overrides={"agents": {"AL": {"mechanisms": {"graded_ground": True}}}})
    result, agent = _rollout.run_errands(on, "AL", "I12", time_limit=3.0,
                                         coefficients=on.coefficients.copy())
    first = agent.transitions[0]
    assert first.cause == "start" and abs(first.time - on.param("graded_ground",
                                                                "settle_time")) < 1e-9
    from hdca_mj.harness.spec import load_experiment
    near_equal = load_experiment("geography_graded").domain   # AR deliberates at its start
    result, demo = _rollout.run_errands(near_equal, "AR", "I12", time_limit=3.0,
                                        graded_learning=True)
    assert demo.graded_count >= 1 and np.any(demo.graded_links)
    assert not np.any(demo.coefficients.graded)      # its own cognition does not use them
