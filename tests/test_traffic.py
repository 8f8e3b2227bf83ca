"""Couriers that share the hallways: the traffic rules alone, placement, and the closed loop
(several couriers meeting, an HDCA team of three from three corners)."""
import dataclasses
import functools
import math

import numpy as np
import pytest

from hdca_mj import rollout
from hdca_mj.agent import traffic
from hdca_mj.agent.domain import load_domain
from hdca_mj.studies import traffic as stress
from hdca_mj.suite import traffic as world_traffic

DOMAIN = load_domain(None)
P = traffic.TrafficParams(**{n: DOMAIN.param("traffic", n) for n in traffic.PARAMS})
R = 0.21            # the couriers' footprint radius, m


def test_every_traffic_value_is_documented_with_unit_and_reason():
    for name in traffic.PARAMS:
        p = DOMAIN.parameters["traffic"][name]
        assert p.unit and p.why, name
    rows = world_traffic.documented_parameters()
    assert {r.name for r in rows} >= {"sensing.courier_range", "placement.spacing",
                                      "service.one_at_a_time", "service.release_after_rest"}
    assert all(r.unit and r.why for r in rows)


def test_an_oncoming_courier_is_a_repeller_shifted_left_and_starts_the_lane():
    # 3 m ahead, coming head-on at 1 m/s (relative 2 m/s with this one's 1 m/s)
    points = traffic.repeller_points([(3.0, 0.0)], [(-2.0, 0.0)], [math.pi], [1.0], R, P)
    (x, y), = points
    # nearest within 1 s: 1 m ahead; perceived passing_offset to the left, at its rim
    assert y > 0 and math.hypot(x, y) == pytest.approx(math.hypot(1.0, P.passing_offset) - R)
    assert traffic.oncoming([(3.0, 0.0)], [math.pi], [1.0], [False], P)
    assert not traffic.oncoming([(3.0, 0.0)], [math.pi], [1.0], [True], P), "at rest"
    assert not traffic.oncoming([(3.0, 0.0)], [math.pi / 2], [1.0], [False], P), "crossing"


def test_a_courier_moving_away_or_out_of_range_is_no_repeller():
    assert traffic.repeller_points([(1.0, 0.0)], [(0.5, 0.0)], [0.0], [1.0], R, P) == []
    assert traffic.repeller_points([(1.0, 0.0)], [(-0.5, 0.0)], [0.0], [0.0], R, P) == []


def test_the_lower_index_has_the_right_of_way():
    # courier 1 at 1 m/s sees courier 0 crossing its path 1 m ahead at 1 m/s (relative
    # velocity (-1, -1)): it yields; courier 0, seeing courier 1 the same way, does not
    offsets, velocities = [(1.0, 0.5)], [(-1.0, -1.0)]
    assert traffic.must_yield(1, offsets, velocities, [math.pi / 2], [1.0], R, P)
    assert not traffic.must_yield(0, offsets, velocities, [math.pi / 2], [1.0], R, P)
    # far, behind, or passing wide: no
    assert not traffic.must_yield(1, [(3.0, 0.0)], [(-1.0, 0.0)], [0.0], [1.0], R, P)
    assert not traffic.must_yield(1, [(-1.0, 0.0)], [(1.0, 0.0)], [0.0], [1.0], R, P)
    assert not traffic.must_yield(1, [(1.0, 1.2)], [(0.0, 0.0)], [0.0], [1.0], R, P)


def test_the_speed_law_brakes_for_where_a_coming_courier_will_be():
    # 2 m ahead in the way, coming at 1 m/s: touching after 2 - 0.42 m, less 1 m in 1 s
    assert traffic.closing_free([(2.0, 0.0)], [(-1.0, 0.0)], [1.0], R, P) == pytest.approx(
        2.0 - 2 * R - 1.0 * P.anticipation_time)
    assert traffic.closing_free([(2.0, 0.0)], [(1.0, 0.0)], [1.0], R, P) == math.inf
    assert traffic.closing_free([(2.0, 0.5)], [(-1.0, 0.0)], [1.0], R, P) == math.inf


def test_several_couriers_at_one_start_are_placed_apart_or_refused():
    free = lambda pts: [0.0]                                           # noqa: E731
    assert world_traffic.spread_starts((5.0, 5.0), 3, free, 0.8, R) == [
        (5.0, 5.0), (5.8, 5.0), (4.2, 5.0)]
    blocked = lambda pts: [-1.0]                                       # noqa: E731
    with pytest.raises(ValueError, match="do not fit apart near it"):
        world_traffic.spread_starts((5.0, 5.0), 2, blocked, 0.8, R)


def test_a_domain_without_traffic_parameters_says_so_with_several_couriers(tmp_path):
    text = DOMAIN.path.read_text()
    start = text.index("[traffic]")
    end = text.index("\n[", start + 1)
    path = tmp_path / "alone.toml"
    path.write_text(text[:start] + text[end + 1:])
    domain = load_domain(path)
    env = rollout.make_env(["I00", "I03"], 2, 5.0, start_yaw=[0.0, 3.1], domain=domain)
    agents = [rollout.make_agent(domain, "AR", env.physics.world_map(), courier=k)
              for k in range(2)]
    with pytest.raises(ValueError, match=r"needs the domain's \[traffic\] parameters"):
        rollout.rollout(env, agents)


def test_stress_cases_force_encounters_with_distinct_goals():
    for n in (2, 3):
        cases = stress.make_cases(n, 60, 0, DOMAIN)
        assert [c.family for c in cases[:6]] == list(stress.FAMILIES)
        for c in cases:
            assert len(c.starts) == len(c.yaws) == len(c.goals) == n
            points = [g for g in c.goals if not isinstance(g, str)]
            assert len(set(points)) == len(points), c       # no two couriers to one point
            for a in range(n):
                for b in range(a + 1, n):
                    assert math.dist(c.starts[a], c.starts[b]) >= 2 * R, c
        head_on = [c for c in cases if c.family == "head_on"]
        assert all(abs(abs(c.yaws[0] - c.yaws[1]) - math.pi) < 1e-9 for c in head_on)
    assert stress.make_cases(2, 12, 5, DOMAIN) == stress.make_cases(2, 12, 5, DOMAIN)


@pytest.mark.slow
@pytest.mark.parametrize("n, index", [(2, 0), (2, 1), (2, 2), (3, 0), (3, 4)])
def test_couriers_meeting_in_a_hallway_pass_without_contact(n, index):
    # head-on, swap, crossing (2 couriers); head-on with a follower, one target for three
    case = stress.make_cases(n, index + 1, 0, DOMAIN)[index]
    r = stress.run_case(DOMAIN, case)
    assert r["status"] == "arrived", r
    assert r["courier_contact_steps"] == 0 and r["wall_contact_steps"] == 0
    assert all(s is not None and s < 3.0 for s in r["slowdown"]), r["slowdown"]


@pytest.mark.slow
def test_three_ar_couriers_from_three_corners_do_their_errands_without_contact():
    results = rollout.run_together(DOMAIN, ["AR", "AR", "AR"], ["I00", "I03", "I30"],
                                   start_yaw=[0.0, math.pi, 0.0])
    for r in results:
        rec = r.record
        assert rec["status"] == "completed", rec["reason"]
        assert rec["courier_contact_steps"] == 0 and rec["wall_contact_steps"] == 0
        assert rec["errands_done"] and rec["min_courier_gap_m"] > 0.0
    assert [r.record["start"] for r in results] == ["I00", "I03", "I30"]


@pytest.mark.slow
def test_a_courier_waits_for_a_target_another_holds_and_the_record_says_how_long():
    # both to the mail room from the same hallway, one behind the other: the second waits
    case = stress.Case(0, "same_target", ((18.0, 9.0), (18.0, 10.2)), (-math.pi / 2,) * 2,
                       ("mail_room", "mail_room"))
    r = stress.run_case(DOMAIN, case)
    assert r["status"] == "arrived" and r["courier_contact_steps"] == 0, r
    assert r["waited_s"][1] > 0.0 and r["waited_s"][0] == 0.0
    assert r["times_s"][1] > r["alone_s"][1]


@pytest.mark.parametrize("argv, message", [
    (["--agents", "AR,AR", "--starts", "I00"], "1 starts for 2 agents"),
    (["--agents", "AR,AR", "--starts", "I00", "I99"], "--starts: start 'I99': valid choices"),
    (["--agents", "AR,AR", "--starts", "I00", "I03", "--start", "I12"],
     "--starts and --start: give one of them"),
])
def test_bad_starts_are_one_line_errors(argv, message, tmp_path, capsys):
    from hdca_mj import cli
    code = cli.main(["video", *argv, "--out", str(tmp_path / "v.mp4")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert not (tmp_path / "v.mp4").exists()


def test_stress_couriers_writes_its_tables(tmp_path, capsys):
    from hdca_mj import cli
    code = cli.main(["stress", "--couriers", "2", "--cases", "2", "--workers", "1",
                     "--out", str(tmp_path / "s")])
    out = capsys.readouterr().out
    assert code == 0, out
    import json
    data = json.loads((tmp_path / "s" / "stress.json").read_text())
    assert data["couriers"] == 2 and len(data["cases"]) == 2
    assert [c["case"]["family"] for c in data["cases"]] == ["head_on", "swap"]
    assert "| all | 2 | arrived 2 |" in (tmp_path / "s" / "stress.md").read_text()


# ---------------------------------------------------------------- couriers at rest, parking
@pytest.fixture(scope="module")
def office_navigator():
    from hdca_mj.agent.agent import make_navigator
    return make_navigator(DOMAIN, stress._world(DOMAIN, None).world_map())


def _seeing(offset, velocity=(0.0, 0.0)):
    """Courier 1's observation of courier 0 (the one other courier)."""
    return {"courier_offset": np.array([[offset]]), "courier_velocity": np.array([[velocity]]),
            "courier_seen": np.array([[1.0]])}


def test_a_park_point_at_a_wall_moves_toward_the_centre_line(office_navigator):
    from hdca_mj.agent import at_rest
    graph = office_navigator.graph
    # 0.12 m from the wall of the hallway x = 12 (walls at 11 and 13): to 0.3 m from it
    x, y = at_rest.parking_point(graph, (12.67, 14.99), 2.0, R, P.park_clearance)
    assert (x, y) == pytest.approx((13.0 - R - P.park_clearance, 14.99))
    assert at_rest.parking_point(graph, (12.2, 14.99), 2.0, R, P.park_clearance) == (12.2, 14.99)
    assert at_rest.parking_point(graph, (12.67, 14.99), 2.0, R, 0.0) == (12.67, 14.99)


def test_the_narrow_gap_beside_a_courier_at_rest_is_closed(office_navigator):
    from hdca_mj.agent import at_rest
    graph = office_navigator.graph
    pose = (0.0, 6.3, math.pi / 2)                  # heading north up the hallway x = 0
    # at rest 0.41 m west of the centre line: 0.38 m to the wall, less than 2 x (R + 0.1)
    (gx, gy), = at_rest.gap_points(graph, _seeing((0.97, 0.41)), 0, pose, R, 2.0,
                                   P.passing_clearance, traffic.AT_REST_SPEED)
    # the gap's middle, in this courier's frame: 0.97 m ahead, 0.81 m to its left
    assert (gx, gy) == pytest.approx((0.97, 1.0 - 0.5 * (1.0 - 0.41 - R)))
    # on the centre line (0.79 m to either wall), or moving: no gap to close
    assert at_rest.gap_points(graph, _seeing((0.97, 0.0)), 0, pose, R, 2.0,
                              P.passing_clearance, traffic.AT_REST_SPEED) == []
    assert at_rest.gap_points(graph, _seeing((0.97, 0.41), (-0.5, 0.0)), 0, pose, R, 2.0,
                              P.passing_clearance, traffic.AT_REST_SPEED) == []


def _rest_lane(*args, **kwargs):
    """The lane of `at_rest.rest_pass` (None when there is none)."""
    from hdca_mj.agent import at_rest
    passing = at_rest.rest_pass(*args, **kwargs)
    return None if passing is None else passing[0]


def test_a_courier_at_rest_is_passed_on_its_wider_side(office_navigator):
    nav = office_navigator
    nav.forget_route()
    pose = np.array([0.0, 6.5, math.pi / 2])
    nav.wheels(pose, np.zeros((1, 2)) + 5.0, np.array([5.0, 5.0]), np.array([0.0, 10.0]))
    lane = functools.partial(_rest_lane, nav, k=0, pose=pose, footprint=R,
                             offset=P.rest_pass_offset, distance=P.rest_pass_distance,
                             lookahead=P.lane_lookahead, at_rest_speed=traffic.AT_REST_SPEED)
    # 1 m ahead, 0.3 m left of the line (west): pass on the right, and the other way round
    assert lane(_seeing((1.0, 0.3))) == (P.rest_pass_offset, P.lane_lookahead)
    assert lane(_seeing((1.0, -0.3))) == (-P.rest_pass_offset, P.lane_lookahead)
    assert lane(_seeing((1.0, 0.3), (-1.0, 0.0))) is None          # moving: not at rest
    assert lane(_seeing((-1.0, 0.3))) is None                     # behind


def test_a_courier_that_went_out_and_back_is_not_deadlocked():
    def stuck(span):
        rules = traffic.Traffic(dataclasses.replace(P, deadlock_span=span), 1, R, 0.1)
        window = int(round(P.deadlock_time / 0.1))
        out = None
        for i in range(window + 1):       # 1 m out and back in deadlock_time, another near
            x = 1.0 - abs(1.0 - 2.0 * i / window)
            out = rules._deadlock((x, 0.0, 0.0), [(1.0, 0.0)], [1.0], [True], 0.1 * i)
        return out is not None
    assert not stuck(1) and stuck(0)


def test_a_courier_at_rest_repels_from_where_it_stands():
    # 1 m ahead, 0.1 m left, at rest; this courier drives at it at 1 m/s (relative (-1, 0))
    def point(anticipate):
        p = dataclasses.replace(P, anticipate_at_rest=anticipate)
        (x, y), = traffic.repeller_points([(1.0, 0.1)], [(-1.0, 0.0)], [0.0], [1.0], R, p,
                                          0.17, [True])
        return x, y
    x, y = point(0)
    # at the rim of its footprint where it stands, straight toward it
    assert math.hypot(x, y) == pytest.approx(math.hypot(1.0, 0.1) - (2 * R - 0.17
                                                                     + P.passing_clearance))
    assert math.atan2(y, x) == pytest.approx(math.atan2(0.1, 1.0))
    # anticipated at this courier's own velocity it would sit at this courier's centre
    assert math.hypot(*point(1)) < 0.01


def test_a_courier_at_rest_off_centre_is_passed_on_the_side_with_room(office_navigator):
    nav = office_navigator
    nav.forget_route()
    # north up the hallway x = 0 (walls at -1 and 1) on a line 0.6 m east of its centre
    # (a route planned there: after a service at a target in the wall, say)
    pose = np.array([0.6, 6.5, math.pi / 2])
    nav._follow([(0.6, 9.0)], (0.6, 6.5))
    assert nav.lane_offset(0.6, 7.5) == pytest.approx(0.0)
    # at rest 1 m ahead at x = 0.45: 0.15 m left (west) of the line, 0.45 m east of centre
    seen = _seeing((1.0, 0.15))
    lane = functools.partial(_rest_lane, nav, seen, 0, pose, R, P.rest_pass_offset,
                             P.rest_pass_distance, P.lane_lookahead, traffic.AT_REST_SPEED)
    # away from it as seen from the line: east, a lane at x = 1.2, beyond the wall
    assert lane() == (P.rest_pass_offset, P.lane_lookahead)
    # on the centre line's side: west, rest_pass_offset beside it (x = -0.15)
    offset, _ = lane((2.0, P.passing_clearance))
    assert offset == pytest.approx(-0.15 - P.rest_pass_offset)
    assert abs(0.6 + offset) <= 1.0 - R - P.passing_clearance


def test_a_footprint_on_a_wall_may_creep_off_it():
    from hdca_mj.agent import wall_escape
    wall = [(-0.1, -0.15), (3.0, 3.0)]          # overlapped behind, to the right
    # the world says 0 both ways; ahead leaves the wall: free up to escape_free
    assert wall_escape.escape_free((0.0, 0.0), wall, [], [], R, P.escape_free) == (
        P.escape_free, 0.0)
    # a courier 0.6 m ahead leaves 0.6 - 2 R; one out of range counts for nothing
    assert wall_escape.escape_free((0.0, 0.0), wall, [(0.6, 0.0)], [1.0], R, 0.3) == (
        pytest.approx(0.6 - 2 * R), 0.0)
    assert wall_escape.escape_free((0.0, 0.0), wall, [(0.6, 0.0)], [0.0], R, 0.3) == (0.3, 0.0)
    # off, or no overlap: the world's free distances as they are
    assert wall_escape.escape_free((0.0, 0.0), wall, [], [], R, 0.0) == (0.0, 0.0)
    assert wall_escape.escape_free((0.5, 0.7), [(1.0, 0.0)], [], [], R, 0.3) == (0.5, 0.7)


def test_a_courier_at_rest_on_the_lanes_side_is_perceived_away_from_the_lane(
        office_navigator):
    from hdca_mj.agent import at_rest, navigation
    nav = office_navigator
    room = (2.0, P.passing_clearance)

    def passing(yaw, dx, dy, aside):
        # north up the hallway x = 0 on its centre line; at rest (dx, dy) from this courier
        nav.forget_route()
        pose = np.array([0.0, 6.5, yaw])
        nav._follow([(0.0, 9.0)], (0.0, 6.5))
        c, s = math.cos(yaw), math.sin(yaw)
        seen = _seeing((c * dx + s * dy, -s * dx + c * dy))
        lane, row, shift = at_rest.rest_pass(nav, seen, 0, pose, R, P.rest_pass_offset,
                                             P.rest_pass_distance, P.lane_lookahead,
                                             traffic.AT_REST_SPEED, room, aside)
        assert row == 0 and lane[0] > 0.0          # west of the centre line: the lane is east
        p = dataclasses.replace(P, rest_pass_aside=aside)
        points = traffic.repeller_points(seen["courier_offset"][0].tolist(), [(-1.0, 0.0)],
                                         [0.0], [1.0], R, p, nav.heading.robot_radius,
                                         [True], [shift])
        turn = navigation.turn_rate(yaw, pose[:2], np.array(nav.lane_point(0.0, 6.5, *lane)),
                                    np.array(points), nav.heading)
        return shift, turn
    assert P.rest_pass_aside > 0.0
    # heading 0.3 rad west of north, at rest 1.1 m ahead at x = -0.05: it lies between this
    # courier's heading and the lane (east); perceived rest_pass_aside west of where it
    # stands (in this courier's frame: to its left), it turns this courier east, toward the
    # lane, faster than where it stands (the attractor alone barely wins there)
    yaw = math.pi / 2 + 0.3
    (sx, sy), toward = passing(yaw, -0.05, 1.1, P.rest_pass_aside)
    c, s = math.cos(yaw), math.sin(yaw)
    assert (c * sx - s * sy, s * sx + c * sy) == pytest.approx((-P.rest_pass_aside, 0.0))
    _, stands = passing(yaw, -0.05, 1.1, 0.0)
    assert toward < stands < 0.0 and toward < 3.0 * stands
    # heading east of north: it is on the heading's other side, and where it stands
    assert passing(math.pi / 2 - 0.3, -0.05, 1.1, P.rest_pass_aside)[0] == (0.0, 0.0)
    # nearer than two footprints and the lane's offset (about to pass): where it stands
    assert passing(yaw, -0.05, 0.9, P.rest_pass_aside)[0] == (0.0, 0.0)



def _completes_without_contact(case, time_limit: float) -> None:
    """Two couriers drive `case` (a stress case): both finish, with no contact at all."""
    outcome, drivers = stress._drive(DOMAIN, case, [0, 1], None, time_limit)
    assert all(d.finished for d in drivers)
    assert int(np.sum(outcome["courier_contacts"])) == 0
    assert int(np.sum(outcome["wall_contacts"])) == 0

def test_a_courier_parked_off_the_centre_line_is_passed_without_contact():
    # the scene of `hdca stress --couriers 2 --seed 4`, case 352: a courier parked 0.09 m off
    # the centre line of the hallway y = 6, the other turning into that hallway with it
    # between its heading and its lane; from where it stands, its repeller turned the
    # passer into the 0.70 m gap beside it (4 ticks of contact with rest_pass_aside = 0)
    case = stress.make_cases(2, 353, 4, DOMAIN)[352]
    _completes_without_contact(case, 120.0)


def test_a_courier_moving_away_beside_this_one_still_repels():
    def points(offset, velocity, reach, at_rest=False):
        p = dataclasses.replace(P, receding_reach=reach)
        return traffic.repeller_points([offset], [velocity], [0.0], [1.0], R, p, 0.17,
                                       [at_rest])
    assert P.receding_reach > 0.0
    # abeam on the left, 0.6 m off, drifting away sideways: a turn left would meet it
    (x, y), = points((0.05, 0.6), (0.0, 0.2), P.receding_reach)
    assert y > 0.0 and math.atan2(y, x) == pytest.approx(math.atan2(0.6, 0.05))
    assert points((0.05, 0.6), (0.0, 0.2), 0.0) == []
    # at rest just behind on the left while this courier drives on (relative (-1, 0))
    assert len(points((-0.1, 0.45), (-1.0, 0.0), P.receding_reach, True)) == 1
    assert points((-0.1, 0.45), (-1.0, 0.0), 0.0, True) == []
    # in the way ahead, moving away: following it is the speed law's; and out of reach
    assert points((0.8, 0.1), (0.3, 0.0), P.receding_reach) == []
    assert points((0.2, -1.2), (0.0, -0.3), P.receding_reach) == []


def test_an_anticipated_overlap_repels_from_where_the_other_courier_is():
    # left ahead at (0.6, 0.3), closing at (-1, -0.6): its nearest approach within a second
    # is 5 cm right of this courier's centre, inside the rim
    def point(bearing):
        p = dataclasses.replace(P, overlap_bearing=bearing)
        (x, y), = traffic.repeller_points([(0.6, 0.3)], [(-1.0, -0.6)], [-2.0], [1.0], R, p,
                                          0.17, [False])
        return x, y
    x, y = point(1)
    assert math.hypot(x, y) < 0.01 and math.atan2(y, x) == pytest.approx(math.atan2(0.3, 0.6))
    x, y = point(0)
    assert math.hypot(x, y) < 0.01 and y < 0.0     # the anticipated point's side: the right


def test_a_courier_passing_one_parked_at_a_corner_keeps_off_it():
    # `hdca stress --couriers 2 --seed 5`, case 40: a courier parked 1.16 m north of the
    # intersection (6, 12); the other, turning north there, passes it on its east side and
    # turns back toward its lane beside it; once abeam, moving away (this courier's own
    # motion), it was no repeller, and the two touched (4 ticks with receding_reach = 0)
    case = stress.make_cases(2, 41, 5, DOMAIN)[40]
    _completes_without_contact(case, 60.0)


def test_a_waypoint_a_courier_at_rest_stands_on_is_passed_beside_it(office_navigator):
    from hdca_mj.agent import at_rest
    nav = office_navigator

    def passes(dx, dy, velocity=(0.0, 0.0)):
        # heading east along y = 6 toward (18, 6), then south to (18, 3); 0.6 m west of
        # (18, 6), with courier 0 seen (dx, dy) from this courier
        nav.forget_route()
        nav._follow([(18.0, 6.0), (18.0, 3.0)], (12.0, 6.0))
        ok = at_rest.pass_covered_waypoint(nav, _seeing((dx, dy), velocity), 0,
                                           (17.4, 6.0, 0.0), R, P.passing_clearance,
                                           traffic.AT_REST_SPEED)
        assert ok == (nav.route == [(18.0, 3.0)])
        return ok
    assert P.pass_covered_waypoint == 1
    assert passes(0.62, 0.15)                   # at rest 0.16 m from the waypoint: passed
    assert not passes(0.62, 0.5)                # 0.5 m from it: it can be reached
    assert not passes(0.62, 0.15, (-0.5, 0.0))  # moving: not at rest
    nav.forget_route()
    nav._follow([(18.0, 6.0)], (12.0, 6.0))     # the last waypoint (the goal) stays
    assert not at_rest.pass_covered_waypoint(nav, _seeing((0.62, 0.15)), 0, (17.4, 6.0, 0.0),
                                             R, P.passing_clearance, traffic.AT_REST_SPEED)


def test_a_courier_parked_on_an_intersection_is_passed_and_not_circled():
    # `hdca stress --couriers 2 --seed 5`, case 64: a courier parked 0.16 m from the centre
    # of the intersection (18, 6), the other's waypoint on its way to the mail room; held off
    # by the parked one's repeller, the other circled it 0.62 m off, never within the 0.45 m
    # waypoint radius, until its time ran out (pass_covered_waypoint = 0)
    case = stress.make_cases(2, 65, 5, DOMAIN)[64]
    _completes_without_contact(case, 60.0)
