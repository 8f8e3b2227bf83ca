"""Path planning over the hallway graph and the heading dynamics, alone."""
import math

import numpy as np
import pytest

from hdca_mj.agent.navigation import HallwayGraph, HeadingParams, turn_rate, wheel_speeds

GRID = {f"I{r}{c}": (6.0 * c, 18.0 - 6.0 * r) for r in range(4) for c in range(4)}
P = HeadingParams(speed=1.0, heading_gain=4.0, attractor_strength=1.0, repeller_range=0.6,
                  repeller_window=4.0, repeller_window_margin=0.2, repeller_weight=1.5,
                  max_turn_rate=4.0, robot_radius=0.18, axle_track=0.3, wheel_radius=0.06,
                  wheel_speed_limit=30.0)


def test_graph_has_the_grid_edges_and_manhattan_distances():
    g = HallwayGraph(GRID, 6.0)
    assert len(g.edges) == 24
    i00, i33 = g.names.index("I00"), g.names.index("I33")
    assert g.dist[i00, i33] == pytest.approx(36.0)


def test_route_goes_through_intersections_to_the_goal():
    g = HallwayGraph(GRID, 6.0)
    length, wps = g.route(np.array([0.0, 4.0]), np.array([18.0, 3.0]))
    assert length == pytest.approx(2 + 18 + 3)
    np.testing.assert_allclose(wps[-1], [18.0, 3.0])
    for w in wps[:-1]:  # every other waypoint is an intersection
        assert any(np.allclose(w, xy) for xy in GRID.values())
    # Same hallway block: straight there.
    length, wps = g.route(np.array([0.0, 9.5]), np.array([0.0, 8.0]))
    assert length == pytest.approx(1.5) and len(wps) == 1


def test_attractor_turns_toward_the_waypoint():
    none = np.zeros((0, 2))
    left = turn_rate(0.0, np.zeros(2), np.array([1.0, 1.0]), none, P)
    right = turn_rate(0.0, np.zeros(2), np.array([1.0, -1.0]), none, P)
    assert left > 0 > right
    assert left == pytest.approx(P.heading_gain * math.sin(math.pi / 4))
    # Behind: full turn rate, not the attractor's vanishing sin().
    assert abs(turn_rate(0.0, np.zeros(2), np.array([-1.0, -0.01]), none, P)) == P.max_turn_rate


def test_repeller_turns_away_from_a_near_obstacle():
    ahead = np.array([5.0, 0.0])
    obstacle_left = np.array([[0.35, 0.12]])    # just left of straight ahead, close
    obstacle_right = np.array([[0.35, -0.12]])
    assert turn_rate(0.0, np.zeros(2), ahead, obstacle_left, P) < 0
    assert turn_rate(0.0, np.zeros(2), ahead, obstacle_right, P) > 0
    # A wall beside the courier (outside the angular window) does not steer it.
    beside = np.array([[0.0, 1.0], [0.0, -1.0]])
    assert turn_rate(0.0, np.zeros(2), ahead, beside, P) == pytest.approx(0.0, abs=1e-3)


def test_wheel_speeds_differential_drive():
    left, right = wheel_speeds(1.0, 2.0, P)
    assert left == pytest.approx((1.0 - 2.0 * 0.15) / 0.06)
    assert right == pytest.approx((1.0 + 2.0 * 0.15) / 0.06)
    assert max(wheel_speeds(5.0, 0.0, P)) == P.wheel_speed_limit


def test_heading_command_integrates_the_dynamics_over_the_tick():
    from hdca_mj.agent.navigation import heading_command
    obstacles = np.array([[0.35, 0.12], [0.0, 1.0]])
    goal = np.array([1.0, 1.0])
    one = heading_command(0.0, np.zeros(2), goal, obstacles, P, 0.1, 1)
    assert one == turn_rate(0.0, np.zeros(2), goal, obstacles, P)
    # Toward a waypoint 45 degrees left, with no obstacles: the heading moves toward it but a
    # tick of integrated dynamics turns less than a tick at the initial rate would.
    many = heading_command(0.0, np.zeros(2), goal, np.zeros((0, 2)), P, 0.1, 4)
    initial = turn_rate(0.0, np.zeros(2), goal, np.zeros((0, 2)), P)
    assert 0.0 < many < initial


def _bits(x: float) -> int:
    return int(np.float64(x).view(np.int64))


def test_heading_command_equals_the_reference_integration():
    """The compiled sub-step integration (`kernels.heading_command`: repellers outside their
    window for the whole tick dropped once) against the plain one (`turn_rate` at every
    sub-step), as bit patterns, over random scenes: obstacles near and far, ahead, beside,
    behind, touching; waypoints all round; the attractor faded; 2 to 6 sub-steps."""
    from hdca_mj.agent.navigation import heading_command, reference_heading_command
    rng = np.random.default_rng(7)
    for i in range(6000):
        yaw = rng.uniform(-np.pi, np.pi)
        position = rng.uniform(-5.0, 5.0, 2)
        waypoint = position + rng.uniform(-3.0, 3.0, 2)
        k = int(rng.integers(0, 7))
        distance = rng.choice([rng.uniform(0.0, 0.2), rng.uniform(0.18, 0.6),
                               rng.uniform(0.5, 4.0)], size=k)
        bearing = rng.uniform(-np.pi, np.pi, k)
        obstacles = np.c_[distance * np.cos(bearing), distance * np.sin(bearing)]
        weight = float(rng.choice([1.0, rng.uniform(0.0, 1.0), 0.0]))
        substeps = 4 if i % 2 else int(rng.integers(2, 7))
        fast = heading_command(yaw, position, waypoint, obstacles, P, 0.1, substeps, weight)
        slow = reference_heading_command(yaw, position, waypoint, obstacles, P, 0.1, substeps,
                                         weight)
        assert _bits(fast) == _bits(slow), (yaw, position, waypoint, obstacles, substeps)


def test_compiled_hypot_is_pythons_bit_for_bit():
    """`kernels.hypot` (CPython's algorithm, compiled) against the running Python's
    `math.hypot` as bit patterns: a million pairs at the scales of obstacle offsets and far
    beyond, subnormals, zeros, infinities and NaN; the C library's hypot (NumPy's) differs
    on some of the same pairs, so the check can fail."""
    import math
    import numba
    from hdca_mj.agent import kernels

    @numba.njit
    def compiled(x, y):
        out = np.empty(x.size)
        for i in range(x.size):
            out[i] = kernels.hypot(x[i], y[i])
        return out

    rng = np.random.default_rng(11)
    n = 250_000
    x = np.concatenate([rng.uniform(-5.0, 5.0, n), rng.uniform(-0.5, 0.5, n),
                        rng.normal(size=2 * n) * 10.0 ** rng.uniform(-310, 300, 2 * n)])
    y = np.concatenate([rng.uniform(-5.0, 5.0, n), rng.uniform(-10.0, 10.0, n),
                        rng.normal(size=2 * n) * 10.0 ** rng.uniform(-310, 300, 2 * n)])
    special = np.array([0.0, -0.0, 3.0, 4.0, 5e-324, 2.0 ** -1022, 1e308, np.inf, -np.inf,
                        np.nan, 1.0, 0.1])
    x = np.concatenate([x, np.repeat(special, special.size)])
    y = np.concatenate([y, np.tile(special, special.size)])
    python = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist())])
    ours = compiled(x, y)
    nan = np.isnan(python)
    assert np.array_equal(np.isnan(ours), nan)
    assert np.array_equal(ours[~nan].view(np.int64), python[~nan].view(np.int64))
    libm = np.hypot(x, y)
    assert np.any(libm[~nan].view(np.int64) != python[~nan].view(np.int64))


def test_locate_by_cells_equals_locate_over_every_block():
    """The per-cell candidate blocks give the same block and projection, to the last bit, as
    the vectorised pass over all blocks: everywhere in and around the office, on block
    boundaries and at intersections (ties) too."""
    from hdca_mj import rollout
    world_map = rollout.make_env("I00").physics.world_map()
    graph = HallwayGraph(world_map["intersections"], world_map["pitch"],
                         world_map["obstacles"])
    rng = np.random.default_rng(5)
    points = [rng.uniform(-3.0, 21.0, 2) for _ in range(4000)]
    points += [np.array(p, dtype=float) for p in ((0, 0), (6, 6), (3, 6), (6, 3), (18, 18),
                                                  (9.0, 12.0), (-0.5, 7.25), (12.0, 0.5))]
    points += [np.round(rng.uniform(-1.0, 19.0, 2) * 2) / 2 for _ in range(1000)]  # cell edges
    for p in points:
        e, proj = graph.locate(p)
        e_all, proj_all = graph.locate_all(p)
        assert e == e_all and proj.tolist() == proj_all.tolist(), p


def _numpy_route(graph, start, goal):
    """`HallwayGraph.route` as it was written on NumPy arrays (np.linalg.norm, NumPy
    scalars): the reference of the plain-float form."""
    es, ps = graph.locate_all(np.asarray(start, dtype=float))
    eg, pg = graph.locate_all(np.asarray(goal, dtype=float))
    to_goal = {b: np.linalg.norm(graph.nodes[b] - pg) for b in graph.edges[eg]}

    def ends(e, point):
        cut = graph._blocks.get(e)
        if cut is None:
            return list(graph.edges[e])
        t = np.dot(point - graph._a[e], graph._ab[e]) / graph._len2[e]
        return [graph.edges[e][0]] if t < cut else [graph.edges[e][1]]

    starts, goals = ends(es, ps), ends(eg, pg)
    if es == eg and (es not in graph._blocks or starts == goals):
        return float(np.linalg.norm(pg - ps)), [pg]
    best, best_pair = np.inf, None
    for a in starts:
        from_start = np.linalg.norm(ps - graph.nodes[a])
        for b in goals:
            length = from_start + graph.dist[a, b] + to_goal[b]
            if length < best:
                best, best_pair = length, (a, b)
    if best_pair is None:
        return float("inf"), [pg]
    return float(best), [graph.nodes[n] for n in graph.node_path(*best_pair)] + [pg]


def test_plain_float_norm_is_numpys_here():
    """The planner's distances are sqrt(dx*dx + dy*dy) in plain floats; NumPy's 2-vector norm
    (a BLAS dot) gives the same bits where the dot is a plain sum of products, as on the
    machines this is run on. A fused multiply-add would differ on several percent of these."""
    from hdca_mj.agent.navigation import _norm2
    rng = np.random.default_rng(11)
    v = rng.normal(size=(50000, 2)) * rng.choice([1e-3, 1.0, 30.0], size=(50000, 1))
    assert all(_bits(_norm2(x, y)) == _bits(float(np.linalg.norm(r)))
               for (x, y), r in zip(v.tolist(), v))


def test_plain_float_route_equals_the_numpy_route():
    """Route lengths and waypoints to the last bit, against the NumPy form: random starts
    and goals over the office (off the hallways too), on the whole graph and on one with cut
    blocks (world events), where some goals cannot be reached."""
    from hdca_mj import rollout
    world_map = rollout.make_env("I00").physics.world_map()
    graph = HallwayGraph(world_map["intersections"], world_map["pitch"],
                         world_map["obstacles"])
    # Both blocks at a corner intersection cut halfway: the corner is an island.
    corner = [e for e, ends in enumerate(graph.edges.tolist()) if 0 in ends]
    cut = graph.without({e: graph._a[e] + 0.5 * graph._ab[e] for e in corner + [7]})
    rng = np.random.default_rng(12)
    goals = [rng.uniform(-1.0, 19.0, 2) for _ in range(30)]
    goals += [np.array(t["approach"], dtype=float) for t in world_map["targets"].values()]
    goals += [graph.nodes[0] + 0.2 * (graph.nodes[b] - graph.nodes[0])
              for b in (sum(graph.edges[e].tolist()) for e in corner)]
    unreachable = 0
    for g in (graph, cut):
        for goal in goals:
            for start in rng.uniform(-2.0, 20.0, (40, 2)):
                length, waypoints = g.route(start, goal)
                want, want_points = _numpy_route(g, start, goal)
                assert _bits(length) == _bits(want), (start, goal)
                # The length alone (no waypoint list): the same bits.
                alone, none = g.route(start, goal, waypoints=False)
                assert _bits(alone) == _bits(want) and none is None, (start, goal)
                assert [tuple(w) for w in waypoints] == [tuple(w.tolist()) for w in want_points]
                unreachable += math.isinf(want)
    assert unreachable > 0           # the cut graph's dead ends were reached


def test_compiled_line_of_sight_equals_the_slab_test():
    """`kernels.segment_clear` (the planner's line of sight) against the readable
    `geometry.segment_clear`: random segments over the office's own boxes and random ones,
    with ends on box edges and axis-parallel or zero-length segments (the d == 0 branches);
    both answers occur."""
    from hdca_mj.agent import kernels
    from hdca_mj.util.geometry import segment_clear
    from hdca_mj import rollout
    world_map = rollout.make_env("I00").physics.world_map()
    graph = HallwayGraph(world_map["intersections"], world_map["pitch"],
                         world_map["obstacles"])
    rng = np.random.default_rng(3)
    answers = set()
    for i in range(4000):
        if i % 2:
            boxes = graph._boxes
        else:
            lo = rng.uniform(-2.0, 2.0, (int(rng.integers(0, 5)), 2))
            boxes = [tuple(b) for b in np.c_[lo, lo + rng.uniform(0.1, 2.0, lo.shape)].tolist()]
        a = rng.uniform(-3.0, 21.0, 2) if i % 2 else rng.uniform(-3.0, 3.0, 2)
        b = a + rng.uniform(-6.0, 6.0, 2)
        if i % 5 == 0:
            b[int(rng.integers(0, 2))] = a[int(rng.integers(0, 2))]    # axis-parallel
        if i % 7 == 0 and boxes:
            a[0] = boxes[0][0]                                       # on a box's edge
        if i % 11 == 0:
            b = a.copy()
        array = np.array(boxes, dtype=float).reshape(-1, 4)
        expected = segment_clear(*a.tolist(), *b.tolist(), boxes)
        assert kernels.segment_clear(*a.tolist(), *b.tolist(), array) == expected, (a, b, boxes)
        answers.add(expected)
    assert answers == {True, False}


def test_compiled_route_length_equals_numpys():
    """`kernels.polyline_length` (the re-planner's length of the route ahead) against
    `navigation.route_length` (np.hypot, np.sum) as bit patterns: 1 to 4099 waypoints, so
    that each branch of NumPy's pairwise summation is taken, over scales 1e-6 to 1e6."""
    from hdca_mj.agent import kernels
    from hdca_mj.agent.navigation import route_length
    rng = np.random.default_rng(13)
    for n in [*range(1, 34), 127, 128, 129, 136, 300, 1000, 4099]:
        for _ in range(60):
            points = rng.uniform(-20.0, 20.0, (n, 2)) * rng.choice([1e-6, 1.0, 1e6], (n, 1))
            x, y = rng.uniform(-20.0, 20.0, 2).tolist()
            want = route_length(np.array([x, y]), [tuple(p) for p in points.tolist()])
            assert _bits(kernels.polyline_length(x, y, points)) == _bits(want), n


def test_compiled_wheel_command_equals_the_readable_drive():
    """`kernels.wheel_command` against `forward_speed`, `target_weight`,
    `reference_heading_command` and `wheel_speeds` in turn, as bit patterns: free space,
    braking, boxed in, backing off, and wheel speeds at their limit."""
    from hdca_mj.agent import kernels
    from hdca_mj.agent.navigation import (SpeedParams, forward_speed, heading_array,
                                          reference_heading_command, target_weight)
    S = SpeedParams(speed=1.0, stop_distance=0.05, braking_time=0.2, reverse_speed=0.3)
    drive = np.array([S.speed, S.stop_distance, S.braking_time, S.reverse_speed,
                      P.axle_track, P.wheel_radius, P.wheel_speed_limit])
    rng = np.random.default_rng(13)
    speeds = set()
    for _ in range(3000):
        yaw = rng.uniform(-np.pi, np.pi)
        position = rng.uniform(-5.0, 5.0, 2)
        waypoint = position + rng.uniform(-3.0, 3.0, 2)
        k = int(rng.integers(0, 7))
        distance = rng.uniform(0.0, 2.0, k)
        bearing = rng.uniform(-np.pi, np.pi, k)
        obstacles = np.c_[distance * np.cos(bearing), distance * np.sin(bearing)]
        free = rng.choice([0.0, 0.03, 0.1, 0.2, 5.0], 2) + rng.uniform(0.0, 0.05, 2)
        v = forward_speed(*free.tolist(), S)
        omega = reference_heading_command(yaw, position, waypoint, obstacles, P, 0.1, 4,
                                          target_weight(v, S))
        expected = (*wheel_speeds(v, omega, P), v)
        got = kernels.wheel_command(yaw, *position.tolist(), *waypoint.tolist(), obstacles,
                                    free, heading_array(P), drive, 0.1, 4)
        assert [_bits(g) for g in got] == [_bits(e) for e in expected], (free, obstacles)
        speeds.add("free" if v == 1.0 else ("back" if v < 0 else "slow"))
    assert speeds == {"free", "back", "slow"}
