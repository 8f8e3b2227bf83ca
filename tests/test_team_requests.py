"""Requests over time for a team (docs/guide/team.md, "Requests"): the team's requests,
served once; team beliefs keep two couriers from going for one; the greedy baseline gives
them out; the team experiment's request figures and claims."""
from __future__ import annotations

import numpy as np
import pytest

from hdca_mj import rollout, teams
from hdca_mj.agent.domain import load_domain
from hdca_mj.harness import team as team_exp

# Two requests at given times, at targets the first courier's errands pass by early.
EVENTS = [{"type": "requests", "target": "payroll", "at": [20.0]},
          {"type": "requests", "target": "mail_room", "at": [25.0]}]
STARTS = teams.random_starts(2, seed=0)


@pytest.fixture(scope="module")
def domain():
    return load_domain()


@pytest.fixture(scope="module")
def runs(domain):
    return {(kind, comm): teams.run_team(domain, kind, STARTS, communication=comm,
                                         time_limit=150.0, events=EVENTS)[0]
            for kind, comm in [("AR", True), ("AR", False), ("greedy", False)]}


def test_a_request_is_the_teams_served_once_by_either_courier():
    # a teammate served payroll's errand: a request there is still served, by courier 1
    e = rollout.make_env(["0,4", "18,3"], 2, team_errands=True,
                         events=[{"type": "requests", "target": "payroll", "at": [0.0]}])
    e.reset()
    pay = list(e.physics.world.targets).index("payroll")
    e.task._done_by[e.physics.world.target_errand[pay]] = 0
    e.task._serviced[0, pay] = 1.0
    e.task.requests.update(0.0)
    request = np.array([False, True])
    near = np.zeros((2, len(e.physics.world.targets)), bool)
    near[1, pay] = True
    e.task._near = lambda physics: near
    e.task._service(e.physics, request)
    assert e.task.requests.records()[0]["served_by"] == 1
    assert e.task.served == [] and e.task.duplicates == []   # the errand: not again


def test_each_request_served_once_and_not_contested_with_communication(runs):
    on = runs[("AR", True)]
    assert on["status"] == "completed"
    assert on["request_summary"]["served"] == 2
    assert sorted(q["target"] for q in on["requests"]) == ["mail_room", "payroll"]
    # the other courier did not go for a request its teammate had claimed
    assert on["request_summary"]["contested"] == 0
    assert all(q["went_for"] == {} for q in on["requests"])
    off = runs[("AR", False)]
    assert off["request_summary"]["served"] == 2
    assert off["request_summary"]["contested"] > 0     # without it both went


def test_the_greedy_baseline_gives_each_open_request_to_one_courier(runs):
    g = runs[("greedy", False)]
    assert g["status"] == "completed" and g["request_summary"]["served"] == 2
    assert g["request_summary"]["contested"] == 0


def test_a_done_report_older_than_a_request_does_not_close_it(domain):
    env = rollout.make_env("I12", 1, domain=domain)
    a = rollout.make_agent(domain, "AR", env.physics.world_map(), courier=0)
    a.join_team()
    from hdca_mj.agent.requests import RequestBeliefs
    a.requests = RequestBeliefs(a)
    ml = domain.tasks.index("MailLetter")
    a.requests.opened_at[ml] = 30.0          # reopened by a request at 30 s
    old = {"courier": 1, "task": None, "since": None, "distance": np.inf,
           "done": [(ml, 12.0)]}             # the teammate's service at 12 s
    a.team.hear(old)
    a.team.update({}, 31.0)
    assert not a.state.beliefs[ml] > 0
    a.team.hear({**old, "done": [(ml, 40.0)]})     # it served the request at 40 s
    a.team.update({}, 41.0)
    assert a.state.beliefs[ml] > 0


def test_request_claims_and_bad_predicates(tmp_path, runs):
    exp = team_exp.load("team_requests")
    assert exp.events and exp.events[0]["type"] == "requests"
    assert all(j["events"] == exp.events for j in team_exp.plan(exp))
    rs = [dict(r, agent="AR", couriers=2, communication=c)
          for (k, c), r in runs.items() if k == "AR"]
    claim = team_exp._Claim(id="x", claim="x", predicate="contested_share", agent="AR",
                            size=2, communication=True, at_most=0.1)
    assert team_exp.evaluate(claim, rs, "greedy")["holds"] is True
    off = claim.model_copy(update={"communication": False})
    assert team_exp.evaluate(off, rs, "greedy")["holds"] is False
    bad = tmp_path / "t.toml"
    bad.write_text('[team]\nagents = ["AR"]\nsizes = [2]\nstart_sets = 1\n'
                   '[[claims]]\nid = "w"\nclaim = "w"\npredicate = "mean_wait"\n'
                   'agent = "AR"\nsize = 2\nat_most = 9.0\n')
    with pytest.raises(Exception, match="claims\\[0\\].predicate: mean_wait needs requests"):
        team_exp.load(bad)


def test_the_team_result_model_checks_a_result(runs):
    from hdca_mj.outputs import schemas
    rs = [dict(r, start_set=0) for r in runs.values()]
    result = {"experiment": "t", "kind": "team", "description": "", "domain": "d",
              "world": "office", "settings": {}, "wall_s": 1.0, "workers": 1,
              "groups": team_exp.groups(rs), "claims": [], "runs": rs}
    schemas.check("team", result)
    with pytest.raises(schemas.SchemaError, match="runs"):
        schemas.check("team", {**result, "runs": [{**rs[0], "makespan_s": "soon"}]})


@pytest.mark.slow
def test_the_adapters_bound_the_new_keys_and_pettingzoo_refuses_requests():
    pytest.importorskip("shimmy")
    from hdca_mj.adapters import gym as hgym
    events = [{"type": "requests", "target": "payroll", "at": [0.5, 0.6]}]
    starts = [[0.0, 4.0], [18.0, 3.0]]
    env = hgym.make(start=starts, n_robots=2, team_errands=True, events=events,
                    time_limit=2.0)
    obs, _ = env.reset(seed=0)
    for key, high in [("team_served", 1.0), ("request_seen", 1.0), ("request_open", 2.0),
                      ("requests_served", 2.0)]:
        assert env.observation_space[key].high.max() == high
    for _ in range(8):
        obs, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
    pz = pytest.importorskip("hdca_mj.adapters.pettingzoo")
    pytest.importorskip("pettingzoo")
    with pytest.raises(ValueError, match="requests over time .* not supported"):
        pz.parallel_env(start=starts, n_robots=2, events=events, time_limit=2.0)
