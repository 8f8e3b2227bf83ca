"""Large worlds: the per-cell tables built per tile equal the brute-force tables, and the
grid-world generator (hdca_mj.suite.generate, `hdca world generate`)."""
from __future__ import annotations

import numpy as np
import pytest

from hdca_mj import cli, rollout
from hdca_mj.agent import navigation
from hdca_mj.agent.agent import make_navigator
from hdca_mj.agent.domain import load_domain
from hdca_mj.suite import sensing
from hdca_mj.suite.generate import grid_world
from hdca_mj.suite.world import load_world


@pytest.fixture(scope="module")
def grid12(tmp_path_factory):
    return str(grid_world(12, 12, closed_fraction=0.2, seed=5,
                          out_dir=tmp_path_factory.mktemp("grid12")))


def _world(name, grid12):
    return grid12 if name == "grid12" else name


@pytest.mark.parametrize("name", ["office", "clinic", "grid12"])
def test_observation_cell_tables_equal_the_brute_force_ones(name, grid12):
    boxes = rollout.make_env(None, world=_world(name, grid12)).physics.boxes
    for k in (6, 2):
        assert boxes.candidate_cells(k) == boxes.candidate_cells_reference(k), k
    reach = sensing.FREE_DISTANCE_RANGE + boxes.footprint_radius
    assert boxes.cells_within(reach) == boxes.cells_within_reference(reach)


@pytest.mark.parametrize("name", ["office", "clinic", "grid12"])
def test_planner_cell_tables_equal_the_brute_force_ones(name, grid12):
    env = rollout.make_env(None, world=_world(name, grid12))
    g = make_navigator(load_domain(), env.physics.world_map()).graph
    args = (g._a, g._ab, g._len2, g.nodes)
    fast, reference = navigation._edge_cells(*args), navigation._edge_cells_reference(*args)
    assert fast["_cell_grid"] == reference["_cell_grid"] == g._cell_grid
    assert fast["_edge_cells"] == reference["_edge_cells"]
    # The graph's tiles, built as looked up: in any order, the same lists.
    lazy = navigation._EdgeTiles(*args)
    nx, ny = lazy.count
    rng = np.random.default_rng(0)
    for i, j in zip(rng.integers(nx, size=50), rng.integers(ny, size=50)):
        assert lazy.cell(int(i), int(j)) == reference["_edge_cells"][i][j]
    assert lazy.all() == reference["_edge_cells"]


def _block_lengths(g) -> np.ndarray:
    n = len(g.nodes)
    dist = np.full((n, n), np.inf)
    np.fill_diagonal(dist, 0.0)
    for a, b in g.edges.tolist():
        dist[a, b] = dist[b, a] = navigation._block_length(g.nodes, a, b)
    return dist


def _assert_same_paths(dist):
    d, nxt = navigation._shortest_paths(dist.copy())
    d_ref, nxt_ref = navigation._shortest_paths_reference(dist.copy())
    np.testing.assert_array_equal(d, d_ref)             # bit for bit, inf where unreachable
    np.testing.assert_array_equal(nxt, nxt_ref)         # -1 where unreachable


@pytest.mark.parametrize("name", ["office", "clinic", "grid12", "grid8"])
def test_shortest_paths_equal_floyd_warshalls_with_its_ties(name, grid12, tmp_path):
    world = grid_world(8, 8, out_dir=tmp_path) if name == "grid8" else _world(name, grid12)
    g = make_navigator(load_domain(), rollout.make_env(
        None, world=str(world)).physics.world_map()).graph
    dist = _block_lengths(g)
    d_ref, nxt_ref = navigation._shortest_paths_reference(dist.copy())
    np.testing.assert_array_equal(g.dist, d_ref)
    np.testing.assert_array_equal(g._next, nxt_ref)
    # A grid's equal-length alternatives: many pairs have more than one shortest route.
    rng = np.random.default_rng(0)
    assert len(g.edges) > len(g.nodes) - 1
    cut = rng.choice(len(g.edges), size=min(3, len(g.edges)), replace=False)
    h = g.without({int(e): (g.nodes[g.edges[e, 0]] + g.nodes[g.edges[e, 1]]) / 2 for e in cut})
    for e in cut:
        a, b = g.edges[e].tolist()
        dist[a, b] = dist[b, a] = np.inf
    d_ref, nxt_ref = navigation._shortest_paths_reference(dist)
    np.testing.assert_array_equal(h.dist, d_ref)
    np.testing.assert_array_equal(h._next, nxt_ref)


def test_shortest_paths_equal_floyd_warshalls_on_random_graphs():
    """Grids with blocks missing (some parts cut off), lengths of a few exact values (ties
    of unequal hop counts) and long extra blocks between random intersections."""
    rng = np.random.default_rng(1)
    for _ in range(120):
        rows, cols = rng.integers(1, 8, size=2)
        n = int(rows * cols)
        dist = np.full((n, n), np.inf)
        np.fill_diagonal(dist, 0.0)
        for a in range(n):
            for b in (a + 1, a + cols):
                if b < n and (b != a + 1 or b % cols) and rng.random() > 0.25:
                    dist[a, b] = dist[b, a] = rng.choice([6.0, 6.5, 5.25, 2.0, 12.0])
        for _ in range(int(rng.integers(0, 4))):
            a, b = rng.integers(n, size=2)
            if a != b:
                dist[a, b] = dist[b, a] = float(rng.integers(1, 30))
        _assert_same_paths(dist)


def test_generated_worlds_validate_and_are_deterministic(tmp_path, grid12):
    w = load_world(grid12)
    assert len(w.intersections) == 144 and w.default_start == "I00_00"
    assert "I11_11" in w.intersections
    assert len(w.hallways) == round(0.8 * 264)          # 20 % of 2 x 12 x 11 closed
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        grid_world(12, 12, closed_fraction=0.2, seed=5, out_dir=out)
    for f in ("grid12x12_s5.xml", "grid12x12_s5.world.toml"):
        assert (a / f).read_bytes() == (b / f).read_bytes()
    other = load_world(grid_world(12, 12, closed_fraction=0.2, seed=6, out_dir=tmp_path / "c"))
    assert other.hallways != w.hallways
    # 4 x 4 with the defaults: the office's layout, targets and names.
    office, small = load_world("office"), load_world(grid_world(4, 4, out_dir=tmp_path / "d"))
    assert small.intersections == office.intersections and small.hallways == office.hallways
    assert small.approach == office.approach and small.targets == office.targets
    env = rollout.make_env(None, world=str(small.manifest))
    ref = rollout.make_env(None, world="office")
    key = np.lexsort(env.physics.boxes.lo.T), np.lexsort(ref.physics.boxes.lo.T)
    np.testing.assert_array_equal(env.physics.boxes.lo[key[0]], ref.physics.boxes.lo[key[1]])
    np.testing.assert_array_equal(env.physics.boxes.hi[key[0]], ref.physics.boxes.hi[key[1]])


def test_generated_8x8_every_point_of_the_graph_is_free_and_ar_starts(tmp_path):
    path = grid_world(8, 8, closed_fraction=0.1, seed=1, out_dir=tmp_path)
    w = load_world(path)
    env = rollout.make_env(None, world=str(path))
    points = list(w.intersections.values()) + list(w.midpoints()) + list(w.approach)
    assert (env.physics.clearance_at(points) > 0.2).all()


def test_world_generate_cli(tmp_path, capsys):
    assert cli.main(["world", "generate", "--rows", "3", "--cols", "5", "--seed", "1",
                     "--out", str(tmp_path)]) == 0
    assert load_world(tmp_path / "grid3x5.world.toml").default_start == "I00"
    for bad in (["--rows", "1", "--cols", "3"], ["--rows", "3", "--cols", "x"],
                ["--rows", "3", "--cols", "3", "--closed-fraction", "1.0"],
                ["--rows", "3", "--cols", "3", "--hallway-width", "3"]):
        capsys.readouterr()
        assert cli.main(["world", "generate", *bad, "--out", str(tmp_path)]) == 2, bad
        err = capsys.readouterr().err.strip()
        assert err.startswith("hdca world generate: error:") and "\n" not in err, err


def test_bench_setup_figures(tmp_path):
    from hdca_mj.studies import bench
    result = bench.run_setup(tmp_path, sizes=[4], progress=lambda _: None)
    (figure,) = result["setup"]
    assert figure["world"] == "grid4x4" and figure["intersections"] == 16
    assert figure["setup_s"] > 0
    assert figure["rss_mb"] >= figure["imports_rss_mb"] > 0   # a small world may add nothing
    assert (tmp_path / "bench_setup.json").is_file()
