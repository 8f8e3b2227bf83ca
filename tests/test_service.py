"""Errand service at the targets."""
import numpy as np
import pytest

from hdca_mj import suite
from hdca_mj.suite import courier

from hdca_mj.suite.world import load_world

TARGETS = load_world().targets
APPROACH_POINTS = dict(zip(TARGETS, load_world().approach))


def make_env(n=1, **kwargs):
    env = suite.load("courier", "errands", task_kwargs=dict(n_robots=n, **kwargs))
    env.reset()
    return env


def serve(env, k, target, service=1.0):
    """Put courier k at the target's approach point and request service for one step."""
    x, y = APPROACH_POINTS[target]
    env.physics.place_courier(k, x, y, 0.0)
    action = np.zeros(env.action_spec().shape)
    action[3 * k + 2] = service
    return env.step(action)


@pytest.mark.parametrize("target,errand,carrying", [
    ("mail_room", 0, [0, 0, 0, 0]),
    ("payroll", 1, [1, 1, 0, 0]),
    ("supply_cabinet", 2, [1, 0, 1, 0]),
    ("admin_office", 2, [1, 0, 1, 0]),
    ("child_pickup", 3, [1, 0, 0, 1]),
])
def test_service_completes_errand(target, errand, carrying):
    env = make_env()
    obs = serve(env, 0, target).observation
    expected_done = np.zeros(4)
    expected_done[errand] = 1.0
    np.testing.assert_array_equal(obs["errands_done"][0], expected_done)
    np.testing.assert_array_equal(obs["carrying"][0], carrying)
    serviced = np.zeros(5)
    serviced[TARGETS.index(target)] = 1.0
    np.testing.assert_array_equal(obs["serviced"][0], serviced)


def test_service_needs_request_above_half():
    env = make_env()
    obs = serve(env, 0, "payroll", service=0.5).observation
    assert obs["serviced"].sum() == 0 and obs["errands_done"].sum() == 0


def test_service_away_from_targets_does_nothing():
    env = make_env()
    # (18, 3.7) is 1.22 m from the mail room; (0, 9) 1.41 m from both pen targets.
    for point in [(0.0, 18.0), (6.0, 6.0), (12.0, 12.0), (18.0, 3.7), (0.0, 9.0)]:
        env.physics.place_courier(0, *point, 0.0)
        obs = env.step(np.array([0.0, 0.0, 1.0])).observation
        assert obs["serviced"].sum() == 0 and obs["errands_done"].sum() == 0
        np.testing.assert_array_equal(obs["carrying"][0], [1, 0, 0, 0])


def test_repeat_service_does_nothing_more():
    env = make_env()
    serve(env, 0, "supply_cabinet")
    for _ in range(3):
        obs = serve(env, 0, "supply_cabinet").observation
    np.testing.assert_array_equal(obs["carrying"][0], [1, 0, 1, 0])
    # The other pen target gives pens too (once), and get_pens stays done.
    obs = serve(env, 0, "admin_office").observation
    obs = serve(env, 0, "admin_office").observation
    np.testing.assert_array_equal(obs["carrying"][0], [1, 0, 2, 0])
    np.testing.assert_array_equal(obs["serviced"][0], [0, 0, 1, 1, 0])
    np.testing.assert_array_equal(obs["errands_done"][0], [0, 0, 1, 0])


def test_all_errands_reward_and_termination():
    env = make_env(n=2)
    rewards = []
    for target in ["mail_room", "payroll", "admin_office", "child_pickup"]:
        ts = serve(env, 0, target)
        rewards.append(ts.reward)
    assert rewards == [0.125, 0.25, 0.375, 0.5]       # courier 1 has done nothing
    assert ts.mid()
    env.physics.place_courier(0, 6.0, 6.0, 0.0)        # away: the targets serve one at a time
    for target in ["mail_room", "payroll", "supply_cabinet"]:
        ts = serve(env, 1, target)
    assert ts.mid() and ts.reward == pytest.approx(0.875)
    ts = serve(env, 1, "child_pickup")
    assert ts.last() and ts.discount == 0.0 and ts.reward == 1.0
    np.testing.assert_array_equal(ts.observation["errands_done"], np.ones((2, 4)))
    # A new episode resets the errands.
    obs = env.reset().observation
    assert obs["errands_done"].sum() == 0 and obs["serviced"].sum() == 0
    np.testing.assert_array_equal(obs["carrying"], [[1, 0, 0, 0]] * 2)


def test_service_is_per_courier():
    env = make_env(n=3)
    obs = serve(env, 1, "payroll").observation
    np.testing.assert_array_equal(obs["errands_done"][:, 1], [0, 1, 0])


def test_service_radius():
    env = make_env(service_radius=0.5)
    obs = serve(env, 0, "payroll").observation            # 1.0 from the site
    assert obs["serviced"].sum() == 0
    env.physics.place_courier(0, 3.0, 11.55, 0.0)         # 0.55 from the site
    obs = env.step(np.array([0.0, 0.0, 1.0])).observation
    assert obs["serviced"].sum() == 0
    env.physics.place_courier(0, 3.0, 11.45, 0.0)         # 0.45 from the site
    obs = env.step(np.array([0.0, 0.0, 1.0])).observation
    assert obs["serviced"][0, 1] == 1.0


def test_default_service_radius_is_1_2():
    import inspect
    assert inspect.signature(courier.Errands).parameters["service_radius"].default == 1.2
    env = make_env()
    # Payroll (3, 11): 1.21 m away, on the hallway y = 12, does nothing; 1.19 m serves.
    for distance, served in [(1.21, 0.0), (1.19, 1.0)]:
        dx = np.sqrt(distance ** 2 - 1.0)
        env.physics.place_courier(0, 3.0 + dx, 12.0, 0.0)
        obs = env.step(np.array([0.0, 0.0, 1.0])).observation
        assert obs["serviced"][0, 1] == served


@pytest.mark.parametrize("target", TARGETS)
def test_service_where_the_agent_asks(target):
    """The agent asks within 1.15 m of a site: on the centre line, 0.57 m either side of the
    approach point; every such point is served (and only by that target)."""
    env = make_env()
    site = env.physics.target_positions()[TARGETS.index(target)]
    approach = np.array(APPROACH_POINTS[target])
    normal = approach - site                              # 1.0 m long
    along = np.array([normal[1], -normal[0]])             # the hallway direction
    expected = np.zeros(5)
    expected[TARGETS.index(target)] = 1.0
    for side in (+1, -1):
        point = approach + side * np.sqrt(1.15 ** 2 - 1.0) * along
        assert np.hypot(*(point - site)) == pytest.approx(1.15)
        env = make_env()
        env.physics.place_courier(0, *point, 0.0)
        obs = env.step(np.array([0.0, 0.0, 1.0])).observation
        np.testing.assert_array_equal(obs["serviced"][0], expected)


def test_a_target_serves_one_courier_at_a_time():
    env = make_env(n=2, start=["I00", "I33"])
    ts = serve(env, 0, "payroll")
    assert ts.observation["serviced"][0, 1] == 1.0
    # Courier 0 is still within the service radius: it holds the payroll target.
    np.testing.assert_array_equal(ts.observation["target_busy"], [[0, 0, 0, 0, 0],
                                                                  [0, 1, 0, 0, 0]])
    x, y = APPROACH_POINTS["payroll"]
    env.physics.place_courier(1, x + 0.5, y, 0.0)     # beside it, 1.1 m from the site
    action = np.zeros(6)
    action[5] = 1.0
    ts = env.step(action)
    assert ts.observation["serviced"][1, 1] == 0.0, "refused while courier 0 holds it"
    env.physics.place_courier(0, 6.0, 6.0, 0.0)       # courier 0 leaves: the target is free
    ts = env.step(action)
    assert ts.observation["serviced"][1, 1] == 1.0
    # now courier 1 holds it (courier 0 sees it busy, courier 1 does not)
    np.testing.assert_array_equal(ts.observation["target_busy"], [[0, 1, 0, 0, 0],
                                                                  [0, 0, 0, 0, 0]])


def test_one_courier_at_a_time_is_switchable(monkeypatch):
    from hdca_mj.suite import traffic
    real = traffic.parameter
    monkeypatch.setattr(traffic, "parameter", lambda section, name: 0.0 if (
        section, name) == ("service", "one_at_a_time") else real(section, name))
    env = make_env(n=2, start=["I00", "I33"])
    serve(env, 0, "payroll")
    x, y = APPROACH_POINTS["payroll"]
    env.physics.place_courier(1, x + 0.5, y, 0.0)
    action = np.zeros(6)
    action[5] = 1.0
    ts = env.step(action)
    assert ts.observation["serviced"][:, 1].tolist() == [1.0, 1.0]
