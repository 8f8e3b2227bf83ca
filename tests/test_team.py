"""Team errands: the suite serves each errand once for the team, the team beliefs of HDCA
couriers (hdca_mj.agent.team), the greedy baseline's assignment (hdca_mj.agent.dispatch),
and one closed loop of two couriers in the office."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hdca_mj import rollout, teams
from hdca_mj.agent import dispatch
from hdca_mj.agent.automaton import FINISHED
from hdca_mj.agent.domain import load_domain


@pytest.fixture(scope="module")
def domain():
    return load_domain()


def _agent(domain, kind="AR", courier=0):
    env = rollout.make_env("I12", 1, domain=domain)
    agent = rollout.make_agent(domain, kind, env.physics.world_map(), courier=courier)
    agent.join_team()
    return agent


def _message(domain, courier, task=None, since=0.0, distance=10.0, done=()):
    return {"courier": courier, "task": None if task is None else domain.tasks.index(task),
            "since": since, "distance": distance,
            "done": [(domain.tasks.index(t), 0.0) for t in done]}


def test_a_teammates_commitment_inhibits_the_intention(domain):
    with_claim, alone = _agent(domain), _agent(domain)
    with_claim.team.hear(_message(domain, 1, "RetrieveCheck"))
    for a in (with_claim, alone):
        a.team.update({}, 0.0)
        a.cognition.step(a.state, None)
        a.team.feed(a.state)
    rc = domain.tasks.index("RetrieveCheck")
    k = domain.param("team", "claimed_intention")
    assert with_claim.team.claimed[rc] > 0 and not alone.team.claimed[rc] > 0
    assert with_claim.state.intentions[rc] == pytest.approx(
        alone.state.intentions[rc] + domain.param("cognition", "dt") * k)
    # the claim is on the errand: the other pen task is claimed with a pen task
    with_claim.team.hear(_message(domain, 1, "GetPensFromSC"))
    with_claim.team.update({}, 0.1)
    assert with_claim.team.claimed[domain.tasks.index("GetPensFromAO")] > 0


def test_a_task_done_by_a_teammate_is_believed_done(domain):
    a = _agent(domain)
    a.mode = domain.tasks.index("MailLetter")
    a.team.hear(_message(domain, 1, "GetChild", done=["MailLetter"]))
    cause = a.team.update({}, 5.0)
    ml = domain.tasks.index("MailLetter")
    assert a.state.beliefs[ml] > 0 and a.state.intentions[ml] == -10.0
    assert cause == "done by teammate:MailLetter"
    assert a.team.record()["done_by_teammates"] == {"MailLetter": 1}
    assert a.completed == []             # believed done, not done by this courier
    # the desk's word: the suite's team_served
    b = _agent(domain)
    row = np.zeros((1, len(domain.tasks)))
    row[0, domain.tasks.index("GetChild")] = 1.0
    b.team.update({"team_served": row}, 1.0)
    assert b.state.beliefs[domain.tasks.index("GetChild")] > 0


def test_the_earlier_claim_wins_then_the_nearer(domain):
    a = _agent(domain)
    ml = domain.tasks.index("MailLetter")
    a.mode, a.team.since, a.team.distance = ml, 0.0, 10.0
    a.team.hear(_message(domain, 1, "MailLetter", since=0.0, distance=5.0))
    a.team.update({}, 0.1)
    assert a.team.yields()                       # same tick, the teammate is nearer
    a.team.hear(_message(domain, 1, "MailLetter", since=0.5, distance=1.0))
    a.team.update({}, 0.6)
    assert not a.team.yields()                   # this courier took it first
    assert ml not in a.team.unclaimed(np.array([ml, 1])).tolist()


def test_the_task_serves_each_team_errand_once():
    # Two couriers, one at each pen place (one errand, get_pens), both asking at once.
    def env(team):
        return rollout.make_env(["0,8", "0,10"], 2, team_errands=team)
    for team in (True, False):
        e = env(team)
        e.reset()
        ts = e.step(np.array([0.0, 0.0, 1.0, 0.0, 0.0, 1.0]))
        sc, ao = 2, 3                                         # observation order
        pens = list(e.physics.world.errands).index("get_pens")
        served = ts.observation["serviced"]
        if team:
            assert served[0, sc] == 1.0 and served[1, ao] == 0.0
            assert ts.observation["team_served"][1, ao] == 1.0
            assert (ts.observation["errands_done"][:, pens] == 1.0).all()
            assert [d["courier"] for d in e.task.duplicates] == [1]
            assert [s["courier"] for s in e.task.served] == [0]
        else:
            assert served[0, sc] == 1.0 and served[1, ao] == 1.0
            assert "team_served" not in ts.observation


def test_the_baselines_assignment(domain):
    d = dispatch.Dispatcher(domain)
    far = np.full(len(domain.tasks), 50.0)
    routes = far.copy()
    routes[domain.tasks.index("GetPensFromAO")] = 3.0
    routes[domain.tasks.index("GetPensFromSC")] = 2.0
    assert domain.tasks[d.assign(0, routes, 0.0)] == "GetPensFromSC"    # nearest target
    # the pens errand is given: its other target is not given to anyone else
    routes2 = far.copy()
    routes2[domain.tasks.index("GetPensFromAO")] = 1.0
    routes2[domain.tasks.index("GetChild")] = 4.0
    assert domain.tasks[d.assign(1, routes2, 0.0)] == "GetChild"
    left = [domain.tasks[d.assign(2, far, 1.0)] for _ in range(2)]
    assert sorted(left) == ["MailLetter", "RetrieveCheck"]
    assert d.assign(0, far, 2.0) == FINISHED


def test_random_starts_are_distinct_and_seeded():
    a, b = teams.random_starts(3, 4), teams.random_starts(3, 4)
    assert a == b and len(set(a)) == 3
    assert teams.random_starts(2, 4) == a[:2]


@pytest.mark.slow
def test_one_courier_of_a_team_is_the_lone_courier(domain):
    record, results = teams.run_team(domain, "AR", ["I12"], time_limit=150.0)
    lone, _ = rollout.run_errands(domain, "AR", "I12", time_limit=150.0)
    assert results[0].record == lone.record
    assert record["tasks_done_twice"] == 0 and record["couriers"] == 1


def test_two_couriers_closed_loop_communication_on_and_off(domain):
    starts = teams.random_starts(2, 0)
    on, _ = teams.run_team(domain, "AR", starts, communication=True, time_limit=200.0)
    off, _ = teams.run_team(domain, "AR", starts, communication=False, time_limit=200.0)
    assert on["status"] == "completed" and off["status"] == "completed"
    assert on["tasks_done_twice"] == 0
    assert sorted(on["served_by"]) == sorted(load_domain_errands())
    # without communication the second courier goes for errands the first has served
    assert off["tasks_done_twice"] > 0
    assert off["makespan_s"] > on["makespan_s"]
    assert math.isfinite(on["total_distance_m"]) and len(on["idle_s"]) == 2


def load_domain_errands():
    from hdca_mj.suite.world import load_world
    return list(load_world("office").errands)


def test_the_channel_reaches_only_teammates_in_range(domain):
    from hdca_mj.agent.team import Channel
    a, b = _agent(domain, courier=0), _agent(domain, courier=1)
    b.mode, b.team.since = domain.tasks.index("GetChild"), 0.0
    Channel([a, b], range_m=5.0).exchange([[0.0, 0.0, 0.0], [12.0, 0.0, 0.0]])
    assert a.team.heard == {}                         # 12 m apart: out of range
    Channel([a, b], range_m=math.inf).exchange([[0.0, 0.0, 0.0], [12.0, 0.0, 0.0]])
    assert a.team.heard[1]["task"] == domain.tasks.index("GetChild")


@pytest.mark.slow
def test_team_hbi_training_sums_the_teams_hebbian_increments():
    from hdca_mj.studies import team_learning
    coefficients, log, domain = team_learning.train_team(max_runs=1, progress=lambda s: None)
    assert len(log) == 1 and log[0]["status"] == "completed"
    assert not (coefficients.sigma == domain.coefficients.sigma).all()   # Hebbian learned
    if not log[0]["criterion_met"]:                                       # BI strengthened
        assert (abs(coefficients.belief) >= abs(domain.coefficients.belief)).all()


def test_done_errand_covers_the_redundancy_set(domain):
    sc, ao = domain.tasks.index("GetPensFromSC"), domain.tasks.index("GetPensFromAO")
    task_only, errand = _agent(domain), _agent(domain)
    errand.join_team(done_errand=True)
    for a in (task_only, errand):
        a.team.hear(_message(domain, 1, done=["GetPensFromSC"]))
        a.team.update({}, 1.0)
        assert a.state.beliefs[sc] > 0
    assert not task_only.state.beliefs[ao] > 0 and errand.state.beliefs[ao] > 0
