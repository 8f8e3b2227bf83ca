"""World events (hdca_mj/suite/events.py) and the agents' interruptions by them
(hdca_mj/agent/perception.py): the suite's blockers and refusals, the route planner's cut
blocks, and closed-loop runs whose records show each event as an interruption followed by a
deliberation."""
import numpy as np
import pytest

from hdca_mj import rollout, suite
from hdca_mj.harness import claims
from hdca_mj.harness import experiments
from hdca_mj.agent.domain import load_domain
from hdca_mj.agent.navigation import HallwayGraph

BLOCKED = [{"type": "hallway_blocked", "hallway": ["I12", "I13"], "from": 0.0, "until": 8.0}]


def _env(events, n_robots=1, start="I12"):
    return suite.load("courier", "errands", task_kwargs={
        "start": start, "start_yaw": 0.0, "events": events, "n_robots": n_robots})


def test_without_events_the_observation_is_unchanged():
    plain = rollout.make_env("I12").reset().observation
    assert "refused" not in plain and "blocked_seen" not in plain
    with_events = _env(BLOCKED).reset().observation
    assert list(with_events)[:8] == list(plain)[:8]
    assert with_events["blocked_seen"].shape == (1, 1)
    assert with_events["refused"].shape == (1, 5)


def test_a_blocker_is_seen_by_the_sensors_touched_as_an_obstacle_and_parked_after():
    env = _env(BLOCKED)
    ts = env.reset()
    # From I12 the blocker's centre (15, 12) is 3 m ahead: perceived, in the courier frame.
    assert ts.observation["blocked_seen"][0, 0] == 1.0
    np.testing.assert_allclose(ts.observation["blocked_offset"][0, 0], [3.0, 0.0], atol=1e-9)
    contacts = 0
    for _ in range(60):                                  # straight on at 0.6 m/s
        ts = env.step([10.0, 10.0, 0.0])
        contacts += int(env.physics.wall_contacts()[0])
    assert contacts > 0, "driving into the blocker is a contact"
    assert ts.observation["free_distance"][0, 0] < 0.05
    near = ts.observation["obstacle_offset"][0, 0]
    assert 0.0 < near[0] < 0.25 and abs(near[1]) < 1e-6     # the blocker, straight ahead
    for _ in range(40):                                      # until 8 s: parked after
        ts = env.step([0.0, 0.0, 0.0])
    assert ts.observation["blocked_seen"][0, 0] == 0.0
    assert ts.observation["free_distance"][0, 0] == 1.0


def test_a_closed_target_refuses_until_its_time_and_a_stock_runs_out():
    events = [{"type": "target_closed", "target": "payroll", "until": 1.0},
              {"type": "target_stock", "target": "mail_room", "items": 1}]
    env = suite.load("courier", "errands", task_kwargs={
        "start": [(3.0, 12.0), (2.5, 12.0)], "start_yaw": 0.0, "events": events,
        "n_robots": 2})
    ts = env.reset()
    ts = env.step([0, 0, 1, 0, 0, 1])                     # both ask at payroll: closed
    np.testing.assert_array_equal(ts.observation["refused"][:, 1], [1.0, 1.0])
    assert not ts.observation["serviced"].any()
    for _ in range(10):
        ts = env.step([0, 0, 0, 0, 0, 0])
    ts = env.step([0, 0, 1, 0, 0, 0])                     # after 1 s courier 0 is served
    assert ts.observation["serviced"][0, 1] == 1.0 and not ts.observation["refused"].any()
    env.physics.place_courier(0, 18.0, 3.0, 0.0)
    env.physics.place_courier(1, 18.0, 3.5, 0.0)            # apart: couriers touch
    ts = env.step([0, 0, 1, 0, 0, 0])                     # the mail room's one item
    assert ts.observation["serviced"][0, 0] == 1.0
    ts = env.step([0, 0, 0, 0, 0, 1])                     # none left for courier 1: empty
    assert ts.observation["refused"][1, 0] == 2.0 and ts.observation["serviced"][1, 0] == 0.0


@pytest.mark.parametrize("events, message", [
    ({"type": "target_closed"}, "a list of event tables"),
    ([{"type": "door"}], r"events\[0\].type: 'door': valid choices are hallway_blocked"),
    ([{"type": "hallway_blocked", "hallway": ["I12", "I23"]}], "not neighbours"),
    ([{"type": "hallway_blocked", "hallway": ["I12", "X"]}], "valid names: I00"),
    ([{"type": "hallway_blocked", "hallway": ["I12", "I13"], "from": 5.0, "until": 5.0}],
     r"until: 5.0: valid range is a time > from"),
    ([{"type": "target_closed", "target": "kitchen", "until": 4.0}],
     "target: 'kitchen': valid choices are mail_room, payroll"),
    ([{"type": "target_stock", "target": "payroll", "items": -1}], "whole number >= 0"),
    ([{"type": "target_stock", "target": "payroll", "items": 1, "until": 3}],
     "until: unknown field of a target_stock event; valid choices are type, target, items"),
])
def test_bad_events_are_one_line_errors_naming_the_field(events, message):
    with pytest.raises(ValueError, match=message):
        _env(events)


def test_a_cut_block_is_routed_around_and_left_by_its_own_side():
    m = rollout.make_env("I00").physics.world_map()
    g = HallwayGraph(m["intersections"], m["pitch"], m["obstacles"])
    e, _ = g.locate((15.0, 12.0))
    cut = g.without({e: (15.0, 12.0)})
    assert g.block_name(e) == "I12-I13"
    assert g.route((12.0, 12.0), (18.0, 12.0))[0] == pytest.approx(6.0)
    length, waypoints = cut.route((12.0, 12.0), (18.0, 12.0))
    assert length == pytest.approx(18.0)                  # round a block
    assert not any(np.allclose(w, (15.0, 12.0)) for w in waypoints)
    # Between I12 and the cut, the way to I13 is back through I12.
    length, waypoints = cut.route((13.5, 12.0), (18.0, 12.0))
    assert np.allclose(waypoints[0], (12.0, 12.0)) and length == pytest.approx(19.5)
    assert g.route((13.5, 12.0), (18.0, 12.0))[0] == pytest.approx(4.5)   # unchanged


@pytest.fixture(scope="module")
def interrupted_runs():
    """AR and ANR from I12 and I03 in each case of experiments/interruptions.toml."""
    exp = experiments.load_experiment("interruptions")
    domain = load_domain()
    out = {}
    for case in experiments.with_cases(exp):
        events = [e.to_dict() for e in case.events]
        for kind in ("AR", "ANR"):
            for start in ("I12", "I03"):
                result, _ = rollout.run_errands(domain, kind, start, events=events)
                out[(case.case, kind, start)] = result.record
    return out


@pytest.mark.slow
def test_every_refusal_and_block_is_an_interruption_followed_by_a_deliberation(
        interrupted_runs):
    kinds = set()
    for key, r in interrupted_runs.items():
        assert r["status"] == "completed", key
        assert r["wall_contact_steps"] == 0, key
        for e in r["perceived"]:
            if e["event"] == "refused":
                assert e["interrupted"], (key, e)   # asked only at the current task's target
            if not e.get("interrupted"):
                continue
            kinds.add(e["event"] + e.get("reason", ""))
            cause = (f"refused:{e['target']}:{e['reason']}" if e["event"] == "refused"
                     else f"blocked:{e['hallway']}")
            follow = [t for t in r["transitions"] if t["time"] == e["time"]
                      and t["cause"] == cause]
            assert len(follow) == 1 and follow[0]["deliberated"], (key, e, r["transitions"])
            assert follow[0]["from"] == e.get("task", follow[0]["from"])
        assert claims.interruptions_deliberated(r) is not False, key
    assert kinds == {"hallway blocked", "refusedclosed", "refusedempty"}


@pytest.mark.slow
def test_the_agents_come_back_to_a_closed_target_and_never_ask_an_empty_one_again(
        interrupted_runs):
    for start in ("I12", "I03"):
        for kind in ("AR", "ANR"):
            r = interrupted_runs[("payroll_closed", kind, start)]
            check = [t["time"] for t in r["tasks"] if t["name"] == "RetrieveCheck"]
            assert check and check[0] >= 45.0
        r = interrupted_runs[("cabinet_empty", "ANR", start)]
        assert [e["event"] for e in r["perceived"]] == ["refused"]     # asked once
        assert "GetPensFromSC" not in r["sequence"] and "GetPensFromAO" in r["sequence"]
        r = interrupted_runs[("hallway_blocked", "AR", start)]
        assert any(e["event"] == "hallway blocked" for e in r["perceived"])


def test_the_interruptions_experiment_has_three_cases_of_one_event_each():
    exp = experiments.load_experiment("interruptions")
    cases = experiments.with_cases(exp)
    assert [c.name for c in cases] == ["interruptions.hallway_blocked",
                                       "interruptions.payroll_closed",
                                       "interruptions.cabinet_empty"]
    assert all(len(c.events) == 1 for c in cases)
    assert exp.agents == ("AR", "ANR", "AL") and len(exp.test_starts) == 16
    # A run's hash names its events: a resumed case never reuses another case's run.
    learned = {"learning": [], "sigma": [], "belief": [], "belief_bar": []}
    hashes = {experiments.run_hash(c, "AR", "I12", 0, learned) for c in cases}
    assert len(hashes) == 3
