"""Requests over time (issue 26): the declaration, the task's book, the agent's beliefs, and
one closed-loop run."""
from __future__ import annotations

import numpy as np
import pytest

from hdca_mj import request_records, rollout
from hdca_mj.agent.domain import load_domain
from hdca_mj.suite.task import parse_events

FIVE = ["mail_room", "payroll", "supply_cabinet", "admin_office", "child_pickup"]


def _times(**kw):
    (e,) = parse_events([{"type": "requests", **kw}])
    return e.times, [e.targets[i] for i in e.which]


@pytest.mark.parametrize("table, message", [
    ({"at": [3.0]}, "name the request's target"),
    ({"target": "payroll", "targets": ["payroll"], "at": [3.0]}, "not both"),
    ({"target": "kitchen", "at": [3.0]}, r"events\[0\].target: 'kitchen': valid choices are "
     "mail_room, payroll"),
    ({"targets": ["payroll", "payroll"], "at": [1.0]}, "each target once"),
    ({"target": "payroll"}, r"give the arrival times \(at = \[...\], s\), a Poisson rate"),
    ({"target": "payroll", "at": [3.0], "rate": 0.1}, "not both"),
    ({"target": "payroll", "at": [-1.0]}, r"at\[0\]: -1.0: valid range is a time >= 0 s"),
    ({"target": "payroll", "at": [1.0], "count": 2}, "count, from and until belong to a "
     "Poisson process"),
    ({"target": "payroll", "rate": 0.0, "count": 3}, r"rate: 0.0: valid range is a rate > 0"),
    ({"target": "payroll", "rate": {"value": 0.1, "unit": "1/min", "why": "x"}, "count": 3},
     r"rate: .*: a number \(1/s\) or a table \{value, unit = \"1/s\", why\}"),
    ({"target": "payroll", "rate": 0.1}, "needs count .arrivals. or until"),
    ({"target": "payroll", "count": 3, "from": 10.0, "until": 5.0},
     "until 5: valid range is a time > from"),
    ({"target": "payroll", "count": 0, "until": 5.0}, r"count: 0: valid range is a whole "
     "number >= 1"),
    ({"target": "payroll", "at": [1.0], "every": 3}, "every: unknown field of a requests "
     "event"),
])
def test_bad_requests_are_one_line_errors_naming_the_field(table, message):
    with pytest.raises(ValueError, match=message) as e:
        parse_events([{"type": "requests", **table}])
    assert "\n" not in str(e.value)


def test_the_poisson_draw_is_seeded_and_deterministic():
    a = _times(targets=FIVE, rate=0.05, count=20, seed=3)
    assert a == _times(targets=FIVE, rate={"value": 0.05, "unit": "1/s", "why": "x"},
                       count=20, seed=3)
    b = _times(targets=FIVE, rate=0.05, count=20, seed=4)
    assert a != b
    times, targets = a
    assert len(times) == 20 and list(times) == sorted(times) and times[0] > 0
    assert set(targets) <= set(FIVE) and len(set(targets)) > 1
    # The gaps are exponential of mean 1/rate: 20 of them from a Generator seeded by 3.
    rng = np.random.default_rng(3)
    assert times == pytest.approx(np.cumsum(rng.exponential(20.0, 20)))
    # until bounds a process; with count and until (no rate) exactly count arrivals there
    bounded, _ = _times(target="payroll", rate=0.05, until=100.0, seed=3)
    assert bounded == tuple(t for t in times if t < 100.0)
    day, _ = _times(targets=FIVE, count=20, **{"from": 30.0}, until=600.0, seed=0)
    assert len(day) == 20 and all(30.0 <= t < 600.0 for t in day)
    assert day == _times(targets=FIVE, count=20, **{"from": 30.0}, until=600.0, seed=0)[0]


def _env(events, n=1, start="I11"):
    return rollout.make_env(start, n, 30.0, events=events)


def test_without_requests_the_observation_is_unchanged():
    plain = _env(None).reset().observation
    with_requests = _env([{"type": "requests", "target": "payroll", "at": [5.0]}]
                         ).reset().observation
    assert list(with_requests) == [*list(plain)[:-1], "request_seen", "request_open",
                                   "requests_served", "time"]
    for k in plain:
        np.testing.assert_array_equal(plain[k], with_requests[k])


def test_the_task_serves_each_request_once_and_records_its_times():
    env = _env([{"type": "requests", "target": "payroll", "at": [0.0, 0.5, 50.0]}])
    ts = env.reset()
    assert ts.observation["request_open"][0].tolist() == [0, 1, 0, 0, 0]   # (t = 0)
    site = env.physics.world_map()["targets"]["payroll"]["approach"]
    env.physics.place_courier(0, *site, 0.0)
    for _ in range(5):
        ts = env.step([0, 0, 0])
    assert ts.observation["request_open"][0, 1] == 2          # the second has arrived
    ts = env.step([0, 0, 1])           # one service: the courier's own errand and a request
    assert ts.observation["serviced"][0, 1] == 1.0
    assert ts.observation["request_open"][0, 1] == 1
    assert ts.observation["requests_served"][0].tolist() == [0, 1, 0, 0, 0]
    ts = env.step([0, 0, 1])                                  # the next request
    ts = env.step([0, 0, 1])                                  # none open: nothing
    assert ts.observation["request_open"][0, 1] == 0
    assert ts.observation["requests_served"][0, 1] == 2
    book = env.task.requests
    assert book.records() == [
        {"target": "payroll", "arrival_s": 0.0, "service_s": 0.5, "served_by": 0},
        {"target": "payroll", "arrival_s": 0.5, "service_s": 0.6, "served_by": 0},
        {"target": "payroll", "arrival_s": 50.0, "service_s": None, "served_by": None}]
    assert book.pending()


def test_a_range_limits_who_perceives_a_request():
    from hdca_mj.suite import requests
    (e,) = parse_events([{"type": "requests", "target": "payroll", "at": [0.0]}])
    env = _env(None)
    book = requests.Book([e], list(env.physics.world.targets), env.physics.target_positions(),
                         1, perception_range=3.0)
    book.update(0.0)
    x, y = env.physics.world_map()["targets"]["payroll"]["site"]
    assert book.perceived(0, x + 2.0, y)[:10] == [0, 1, 0, 0, 0, 0, 1, 0, 0, 0]
    assert book.perceived(0, x + 4.0, y)[:10] == [0] * 10


def _agent_and_observation():
    env = _env([{"type": "requests", "target": "payroll", "at": [1000.0]}], start="I12")
    obs = {k: v.copy() for k, v in env.reset().observation.items()}
    agent = rollout.make_agent(load_domain(), "ANR", env.physics.world_map())
    return agent, obs


def test_a_request_reopens_a_done_task_feeds_it_and_interrupts_with_its_cause():
    agent, obs = _agent_and_observation()
    domain = agent.domain
    rc = domain.tasks.index("RetrieveCheck")
    row = list(agent.target_rows if agent.target_rows is not None
               else range(len(domain.tasks)))[rc]
    tick = 0.0

    def step():
        nonlocal tick
        obs["time"][0] = tick
        agent.step(obs)
        tick = round(tick + 0.1, 6)
    step()                                            # the start: MailLetter first
    obs["serviced"][0, row] = 1.0                      # the world: RetrieveCheck done
    step()
    assert agent.done[rc] and agent.state.intentions[rc] < -9.9    # the completion reset
    for _ in range(5):
        step()
    assert agent.transitions[-1].cause != "request:payroll"
    obs["request_open"][0, row] = 1.0                  # a request arrives at payroll
    step()
    assert not agent.done[rc]                          # reopened: not done
    assert agent.state.beliefs_bar[rc] == 10.0
    assert agent.requests.log[-1] == {"time": 0.7, "event": "request", "target": "payroll",
                                      "task": "RetrieveCheck", "open": 1, "reopened": True}
    before = agent.state.intentions[rc]
    while agent.state.intentions[rc] <= 0.0:           # the link raises it (1/s)
        step()
        assert tick < 20.0
    # (without the link, about 0.2/s here: the leak and the not-done belief's term)
    assert agent.state.intentions[rc] > before + 0.8 * (tick - 0.8)
    step()                                             # a candidate: the interruption
    t = agent.transitions[-1]
    assert t.cause == "request:payroll" and t.deliberated
    assert "RetrieveCheck" in t.sequence
    assert agent.requests.log[-1]["event"] == "request interrupted"
    # Served by another courier: the count falls to 0 and the task is done again.
    obs["request_open"][0, row] = 0.0
    step()
    assert agent.done[rc] and agent.requests.log[-1]["event"] == "request gone"


def test_a_lone_courier_serves_requests_at_given_times():
    domain = load_domain()
    events = [{"type": "requests", "target": "payroll", "at": [5.0]},
              {"type": "requests", "target": "mail_room", "at": [30.0]}]
    result, agent = rollout.run_errands(domain, "AR", "I12", time_limit=120.0, events=events)
    r = result.record
    assert r["status"] == "completed", r["reason"]
    served = [(q["target"], q["served_by"]) for q in r["requests"]]
    assert served == [("payroll", 0), ("mail_room", 0)]
    for q in r["requests"]:
        assert q["arrival_s"] <= q["start_s"] <= q["service_s"]
        assert q["wait_s"] == pytest.approx(q["service_s"] - q["arrival_s"])
    # The mail room was done before its request (the first errand): reopened, it
    # interrupted with its cause, a deliberation, and the courier went back.
    ml = [t for t in r["transitions"] if t["cause"] == "request:mail_room"]
    assert ml and ml[0]["deliberated"]
    assert r["sequence"].count("MailLetter") == 2
    assert r["completion_time_s"] >= r["requests"][-1]["service_s"]
    summary = request_records.summary(r["requests"])
    assert summary["served"] == 2 and summary["worst_wait_s"] >= summary["mean_wait_s"]
    from hdca_mj.outputs import schemas
    schemas.RunRecord.model_validate(r)


def test_the_wait_claims_count_every_served_request_and_fail_on_one_left():
    from hdca_mj.harness import claims

    def run(agent, waits):
        qs = [{"target": "payroll", "arrival_s": 0.0, "start_s": 0.0,
               "service_s": None if w is None else w, "served_by": None if w is None else 0,
               "wait_s": w, "also_began": []} for w in waits]
        return {"agent": agent, "start": "I12", "seed": 0, "sequence": [], "transitions": [],
                "requests": qs}
    result = {"section": "req", "runs": [run("AR", [10.0, 30.0]), run("AR", [20.0]),
                                         run("ANR", [5.0, None])]}

    def check(**kw):
        return claims.evaluate(claims.ClaimSpec(id="x", claim="c", **kw), result, 0.1)
    mean = check(agent="AR", predicate="mean_wait", max=20.0)
    assert mean["value"] == 20.0 and mean["holds"]
    worst = check(agent="AR", predicate="worst_wait", max=25.0)
    assert worst["value"] == 30.0 and worst["holds"] is False
    left = check(agent="ANR", predicate="worst_wait", max=100.0)
    assert left["value"] == 5.0 and left["holds"] is False and "1 not served" in left["ours"]
    served = check(agent="*", predicate="requests_served", min=1.0)
    assert (served["count"], served["of"], served["holds"]) == (2, 3, False)


@pytest.mark.slow
def test_a_request_brings_a_finished_courier_back_and_a_time_limit_leaves_it_open():
    events = [{"type": "requests", "target": "mail_room", "at": [70.0]}]
    result, agent = rollout.run_errands(load_domain(), "AR", "I12", time_limit=85.0,
                                        events=events)
    r = result.record
    back = [t for t in r["transitions"] if t["from"] == "finished"]
    assert back and back[0]["cause"] == "request:mail_room" and back[0]["time"] > 70.0
    assert r["status"] == "timeout" and r["reason"].endswith("(0 of 1 requests served)")
    assert r["completion_time_s"] is None            # it had left the finished mode
    assert r["requests"][0]["service_s"] is None and r["requests"][0]["start_s"] is not None
