"""Navigation: the deliberative path planner and the dynamical-systems heading control.

Path planning (deliberative level, paper Fig. 1): shortest paths over the hallway graph, whose
nodes are the intersections and whose edges are the hallway blocks between neighbours. A
point anywhere in a hallway is located on its block; a route is that point, the
intersections in order, and the goal.

Heading control (reactive level, after Large, Christensen & Bajcsy 1999): at constant speed
v, the heading phi obeys

  dphi/dt = gain * (|w_tar| f_tar + |w_obs| f_obs)
  f_tar   = -a sin(phi - psi_tar)                             attractor: the next waypoint
  f_obs   = sum_i R_i W_i D_i                                  one repeller per obstacle
    R_i   = ((phi - psi_i) / dpsi_i) exp(1 - |phi - psi_i| / dpsi_i)
    W_i   = (tanh(h1 (cos(phi - psi_i) - cos(2 dpsi_i + sigma))) + 1) / 2
    D_i   = exp(-r_i / d0)
    dpsi_i = asin(R_robot / d_i)

where each obstacle is the nearest point of a wall, office block or hallway obstacle (one
virtual obstacle per static object), at distance d_i from the courier's centre and r_i from
its rim. The commanded turn rate is dphi/dt, clipped; wheel speeds follow from (v, omega).

Forward speed (ours, not the paper's: the paper's kinematic couriers keep a constant speed, and
a physical courier pressed nose-first against a wall at constant speed cannot turn away from
it): with f_ahead and f_behind the free distances the courier's footprint can drive straight
ahead and back before it touches anything (the world's `free_distance` sensor),

  v = min(v_free, (f_ahead - s_stop) / tau)               bounded below by
      max(-v_reverse, -(f_behind - s_stop) / tau)         (the midpoint where the two cross)

so v is the paper's constant speed wherever more than s_stop + v_free tau is free ahead; the
courier brakes when the way ahead closes, stops at s_stop, and backs off, as far as the room
behind allows, when it is nearer than s_stop or touching. The attractor's weight |w_tar| is
v / v_free (clipped to [0, 1]): 1 in free space; where the way is blocked the repellers alone
turn the courier in place until the way ahead is free.

Size: over 500 lines because the navigator is one equation set (the heading dynamics
with its attractor and repellers, the speed law, the route planner over the hallway graph)
that a reader finds in one place, with its compiled forms' Python references beside them.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Mapping, Sequence

import numpy as np

from hdca_mj.agent import kernels
from hdca_mj.util.geometry import TILE, grown_search, tiles


@dataclasses.dataclass(frozen=True)
class HeadingParams:
    speed: float              # m/s
    heading_gain: float
    attractor_strength: float  # 1/s
    repeller_range: float     # m (d0)
    repeller_window: float    # h1
    repeller_window_margin: float  # rad (sigma)
    repeller_weight: float
    max_turn_rate: float      # rad/s
    robot_radius: float       # m
    axle_track: float         # m
    wheel_radius: float       # m
    wheel_speed_limit: float  # rad/s


@dataclasses.dataclass(frozen=True)
class SpeedParams:
    speed: float              # m/s, v_free
    stop_distance: float      # m, s_stop
    braking_time: float       # s, tau
    reverse_speed: float      # m/s, v_reverse


_EDGE_CELL = 0.5       # m, cell size of `HallwayGraph.locate`'s candidate blocks
_EDGE_CELL_INV = 1.0 / _EDGE_CELL


def _block_length(nodes: np.ndarray, a: int, b: int) -> float:
    """Length (m) of the hallway block between intersections a and b."""
    return float(np.hypot(*(nodes[a] - nodes[b])))


def _shortest_paths(dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All-pairs shortest distances and next hops from the block lengths `dist` (inf: no
    block; 0 on the diagonal): distances by Dijkstra from every intersection
    (scipy.sparse.csgraph.dijkstra), next hops by Floyd-Warshall's tie rule
    (`_shortest_paths_reference`, which this routine replaces: cubic, 5 s at 1,024
    intersections).

    The tie rule. Floyd-Warshall over the intersections k = 0, 1, ... in order, replacing a
    route only by a strictly shorter one, settles the route i -> j at the least k such that
    some shortest route has no intermediate intersection above k; call it m(i, j) (-1 when
    the direct block is a shortest route). Its next hop is then j if m(i, j) = -1, else the
    next hop from i to m(i, j). Over the shortest-route DAG from i, m(i, v) is the least,
    over v's predecessors u, of -1 if u = i, else max(m(i, u), u); every predecessor is
    nearer to i than v, so the DAG settles them in order (`kernels.next_hops`, compiled: a
    pass over the blocks per source).

    Equal to the reference, distances and next hops bit for bit, wherever the sums of block
    lengths along routes are exact in binary floating point (block lengths that are
    integers, or multiples of a power of two, of metres: every shipped world and the
    generated ones at the default pitch; tests/test_bigworld.py checks it with ties).
    Otherwise Dijkstra's sums (from the start along the route) may differ from
    Floyd-Warshall's (split at k) in the last bit, and ties are decided on Dijkstra's sums.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    n = len(dist)
    block = np.isfinite(dist)
    np.fill_diagonal(block, False)
    heads, tails = np.nonzero(block)
    blocks = csr_matrix((dist[heads, tails], (heads, tails)), shape=(n, n))
    d = dijkstra(blocks, directed=True)
    return d, kernels.next_hops(d, blocks.indptr.astype(np.int64),
                                blocks.indices.astype(np.int64), blocks.data)


def _shortest_paths_reference(dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`_shortest_paths` by Floyd-Warshall (the reference form; tests compare the two)."""
    n = len(dist)
    nxt = np.where(np.isfinite(dist), np.arange(n)[None, :], -1)
    for k in range(n):
        via = dist[:, k:k + 1] + dist[k:k + 1, :]
        better = via < dist
        dist = np.where(better, via, dist)
        nxt = np.where(better, nxt[:, k:k + 1], nxt)
    return dist, nxt


@functools.lru_cache(maxsize=8)
def _graph_tables(intersections: tuple, segments: "tuple | float", boxes: tuple) -> dict:
    """`HallwayGraph`'s tables for a map (hashable arguments): nodes, edges, all-pairs
    distances and next hops (`_shortest_paths`), the boxes, and `locate`'s per-cell candidate
    blocks (`_EdgeTiles`: a tile's squares are built when one of them is first looked up).
    Arrays are read-only and a square's list a tuple: graphs share them, no run can change
    them (filling a tile in adds the lists every graph of the map would build)."""
    names = [name for name, _ in intersections]
    nodes = np.array([xy for _, xy in intersections], dtype=float)
    n = len(names)
    dist = np.full((n, n), np.inf)
    np.fill_diagonal(dist, 0.0)
    edges = []
    if isinstance(segments, float):          # a uniform grid: neighbours at the pitch
        pitch = segments
        for a in range(n):
            for b in range(a + 1, n):
                delta = np.abs(nodes[a] - nodes[b])
                if np.isclose(delta.max(), pitch) and np.isclose(delta.min(), 0.0):
                    dist[a, b] = dist[b, a] = pitch
                    edges.append((a, b))
    else:
        for a, b in segments:
            dist[a, b] = dist[b, a] = _block_length(nodes, a, b)
            edges.append((a, b))
    if not edges:
        raise ValueError("world map: no hallway segments between intersections")
    edges = np.array(edges)
    dist, nxt = _shortest_paths(dist)
    a_end = nodes[edges[:, 0]]
    ab = nodes[edges[:, 1]] - a_end
    tables = {"names": names, "nodes": nodes, "edges": edges, "dist": dist, "_next": nxt,
              "_boxes": [(cx - hx, cy - hy, cx + hx, cy + hy) for (cx, cy), (hx, hy) in boxes],
              "_a": a_end, "_ab": ab, "_len2": np.einsum("ij,ij->i", ab, ab)}
    edge_tiles = _EdgeTiles(a_end, ab, tables["_len2"], nodes)   # built as looked up
    tables["_cell_grid"], tables["_edge_cell"] = edge_tiles.grid(), edge_tiles.cell
    tables["_edge_rows_of"] = edge_tiles.cells
    tables.update(_route_tables(nodes, edges, dist, nxt))
    for value in tables.values():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    tables["names"], tables["_boxes"] = tuple(names), tuple(tables["_boxes"])
    tables["_box_array"] = np.array(tables["_boxes"], dtype=float).reshape(-1, 4)
    tables["_box_array"].setflags(write=False)
    return tables


def _route_tables(nodes: np.ndarray, edges: np.ndarray, dist: np.ndarray, nxt: np.ndarray
                  ) -> dict:
    """`route`'s tables as plain floats and ints (nested tuples): it runs at every re-plan,
    and NumPy scalars cost more than the arithmetic on them."""
    return {"_node_xy": tuple(tuple(xy) for xy in nodes.tolist()),
            "_ends": tuple(tuple(e) for e in edges.tolist()),
            "_dist_rows": tuple(tuple(row) for row in dist.tolist()),
            "_next_rows": tuple(tuple(row) for row in nxt.tolist())}


def _norm2(dx: float, dy: float) -> float:
    """The length of (dx, dy) as `np.linalg.norm` of a 2-vector computes it where NumPy's
    BLAS dot is a plain sum of products (sqrt(dx*dx + dy*dy), no fused multiply-add; this
    machine's, tests/test_navigation.py), in plain floats."""
    return math.sqrt(dx * dx + dy * dy)


_EDGE_RHO = 3.0        # m, a tile's first search radius for blocks (grown x1.25 as needed)


def _edge_keep(corner: np.ndarray, a_end: np.ndarray, ab: np.ndarray, len2: np.ndarray,
               with_reach: bool = False):
    """`_edge_cells`' test of the cells with lower corners `corner` (a, b, 2) against the
    blocks (a_end, ab, len2): keep (a, b, E), and with `with_reach` also each cell's least
    largest corner distance + 1e-9 (a, b)."""
    def dist(points):                                   # (..., 2) -> (..., E)
        p = points[..., None, :]
        t = np.clip(np.einsum("...ij,ij->...i", p - a_end, ab) / len2, 0, 1)
        v = a_end + t[..., None] * ab - p
        # np.linalg.norm(v, axis=-1)'s arithmetic (sqrt of x*x + y*y), without its overhead.
        x, y = v[..., 0], v[..., 1]
        return np.sqrt(x * x + y * y)

    half = _EDGE_CELL / 2
    near = dist(corner + half) - half * math.sqrt(2.0)
    far = np.max([dist(corner + (u, v)) for u in (0, _EDGE_CELL) for v in (0, _EDGE_CELL)],
                 axis=0)
    reach = far.min(axis=-1, keepdims=True) + 1e-9
    keep = near <= reach
    return (keep, reach[..., 0]) if with_reach else keep


def _edge_grid(nodes: np.ndarray):
    lo = nodes.min(axis=0) - 1.0
    count = np.ceil((nodes.max(axis=0) + 1.0 - lo) / _EDGE_CELL).astype(int)
    ix, iy = np.meshgrid(np.arange(count[0]), np.arange(count[1]), indexing="ij")
    corner = np.stack([ix, iy], axis=-1) * _EDGE_CELL + lo            # (nx, ny, 2)
    return lo, count, corner


def _edge_rows(a_end, ab, len2):
    return [(e, *a_end[e].tolist(), *ab[e].tolist(), float(len2[e])) for e in range(len(ab))]


class _EdgeTiles:
    """`_edge_cells`' lists built tile by tile (util.geometry.tiles), each on the first
    look-up of one of its squares (`cell`) or all at once (`all`). A courier's runs look
    up a few hundred of a large world's tiles, and a tile's lists cost about a millisecond:
    a 32 x 32 world's 2,000 tiles (2.5 s) are not built at setup. The lists do not depend
    on which tiles were built before, nor in which order (tests/test_bigworld.py)."""

    def __init__(self, a_end, ab, len2, nodes):
        self.lo, count, self.corner = _edge_grid(nodes)
        self.count = (int(count[0]), int(count[1]))
        self.a_end, self.ab, self.len2 = a_end, ab, len2
        self.rows = _edge_rows(a_end, ab, len2)
        self.seg_lo = np.minimum(a_end, a_end + ab)
        self.seg_hi = np.maximum(a_end, a_end + ab)
        # cells[i][j]: the tuple of rows, None until its tile is built.
        self.cells = [[None] * self.count[1] for _ in range(self.count[0])]

    def cell(self, i: int, j: int) -> tuple:
        """Square (i, j)'s rows, building its tile first if it is not built."""
        if self.cells[i][j] is None:
            i0, j0 = i - i % TILE, j - j % TILE
            self._build(i0, min(i0 + TILE, self.count[0]), j0, min(j0 + TILE, self.count[1]))
        return self.cells[i][j]

    def all(self) -> tuple:
        """Every square's rows (tuples of tuples), every tile built."""
        for i0, i1, j0, j1 in tiles(*self.count):
            if self.cells[i0][j0] is None:
                self._build(i0, i1, j0, j1)
        return tuple(tuple(column) for column in self.cells)

    def _build(self, i0, i1, j0, j1) -> None:
        a_end, ab, len2 = self.a_end, self.ab, self.len2
        tile = self.corner[i0:i1, j0:j1]
        g = np.maximum(0.0, np.maximum(self.seg_lo - (tile[-1, -1] + _EDGE_CELL),
                                       tile[0, 0] - self.seg_hi))
        gap = np.hypot(g[:, 0], g[:, 1])
        h = _EDGE_CELL / 2 * math.sqrt(2.0)
        sub, keep, _ = grown_search(
            gap, _EDGE_RHO, h + 1e-6, 1, lambda: _edge_keep(tile, a_end, ab, len2),
            lambda s: _edge_keep(tile, a_end[s], ab[s], len2[s], True))
        # Every square's kept blocks at once: nonzero runs square by square, blocks ascending.
        cell_a, cell_b, kept = np.nonzero(keep)
        width = j1 - j0
        ends = np.cumsum(np.bincount(cell_a * width + cell_b,
                                     minlength=(i1 - i0) * width)).tolist()
        blocks = sub[kept].tolist()
        rows, cells, lo_end = self.rows, self.cells, 0
        for c, hi_end in enumerate(ends):
            cells[i0 + c // width][j0 + c % width] = tuple(
                [rows[e] for e in blocks[lo_end:hi_end]])
            lo_end = hi_end

    def grid(self) -> tuple:
        return (float(self.lo[0]), float(self.lo[1]), self.count[0], self.count[1])


def _edge_cells(a_end: np.ndarray, ab: np.ndarray, len2: np.ndarray, nodes: np.ndarray) -> dict:
    """Per _EDGE_CELL square over the graph's extent (1 m beyond it), the blocks that can
    be nearest to some point of the square, in block order: for a square of centre c and
    half-diagonal h, no point of it is nearer to block e than dist(c, e) - h nor farther
    than its largest corner distance (distance to a segment is convex); a block whose
    least exceeds the smallest largest is never nearest there.

    Built per tile (`_EdgeTiles`, util.geometry.tiles) against the blocks whose bounding
    box comes within rho + h of the tile (no other block can be kept, nor be the nearest,
    in a square whose smallest largest distance is within rho; rho grows until every
    square's is): the same lists as `_edge_cells_reference`, at a cost that grows with the
    floor, not with floor x blocks. Every tile at once here; the planner's graph builds a
    tile when it first looks up one of its squares (`_EdgeTiles.cell`)."""
    built = _EdgeTiles(a_end, ab, len2, nodes)
    return {"_cell_grid": built.grid(), "_edge_cells": built.all()}


def _edge_cells_reference(a_end: np.ndarray, ab: np.ndarray, len2: np.ndarray,
                          nodes: np.ndarray) -> dict:
    """`_edge_cells` by every square against every block (the brute-force form; tests
    compare the two)."""
    lo, count, corner = _edge_grid(nodes)
    keep = _edge_keep(corner, a_end, ab, len2)
    rows = _edge_rows(a_end, ab, len2)
    return {"_cell_grid": (float(lo[0]), float(lo[1]), int(count[0]), int(count[1])),
            "_edge_cells": tuple(tuple(tuple(rows[e] for e in np.flatnonzero(keep[i, j]))
                                       for j in range(count[1])) for i in range(count[0]))}


class HallwayGraph:
    """Shortest paths through the hallway intersections of a world's map.

    Args:
      intersections: name -> (x, y) in metres.
      pitch: with no `hallways`, the distance between neighbouring intersections of a
        uniform grid (m): neighbours are the pairs at exactly this distance along x or y.
      boxes: the world's static boxes, each {"center": (x, y), "half_size": (hx, hy)} in
        metres, axis-aligned (`visible` tests against them; none: everything is visible).
      hallways: the hallway segments, pairs of intersection names (the world's
        `world_map()["hallways"]`); each is a straight block of its Euclidean length.
    """

    def __init__(self, intersections: Mapping[str, Sequence[float]], pitch: float | None = None,
                 boxes: Sequence[Mapping] = (), hallways: Sequence[Sequence[str]] | None = None):
        names = list(intersections)
        if hallways is not None:
            segments = tuple(sorted(tuple(sorted((names.index(a), names.index(b))))
                                    for a, b in hallways))
        elif pitch is not None:
            segments = None
        else:
            raise ValueError("hallway graph: the hallway segments or a grid pitch are needed")
        key = (tuple((name, tuple(float(v) for v in xy)) for name, xy in intersections.items()),
               segments if segments is not None else float(pitch),
               tuple((tuple(float(v) for v in b["center"]), tuple(float(v) for v in b["half_size"]))
                     for b in boxes))
        # Shortest paths and the per-cell candidate blocks cost more than a twentieth of a
        # run to build: built once per process for each map (the blocks' tiles as looked
        # up), read-only, shared.
        self.__dict__.update(_graph_tables(*key))
        self._goals: dict = {}

    # Blocked hallway blocks (`without`): block index -> where along it (0..1) it is blocked.
    _blocks: Mapping[int, float] = {}

    def block_name(self, e: int) -> str:
        """A hallway block by its two intersections, e.g. "I12-I13"."""
        a, b = self.edges[e].tolist()
        return f"{self.names[a]}-{self.names[b]}"

    def without(self, blocks: Mapping[int, Sequence[float]]) -> "HallwayGraph":
        """This graph with the hallway blocks `blocks` (block index -> the point, m, where
        it is blocked) cut: no route passes a cut point. Shortest paths are recomputed
        over the other blocks; a start or goal on a cut block reaches only the end on its
        side of the cut. The tables of this graph are not changed."""
        g = object.__new__(HallwayGraph)
        g.__dict__.update(self.__dict__)
        g._goals = {}
        g._blocks = {}
        for e, point in blocks.items():
            t = ((float(point[0]) - self._a[e][0]) * self._ab[e][0]
                 + (float(point[1]) - self._a[e][1]) * self._ab[e][1]) / self._len2[e]
            g._blocks[int(e)] = min(1.0, max(0.0, t))
        n = len(self.nodes)
        dist = np.full((n, n), np.inf)
        np.fill_diagonal(dist, 0.0)
        for e, (a, b) in enumerate(self.edges.tolist()):
            if e not in g._blocks:
                dist[a, b] = dist[b, a] = _block_length(self.nodes, a, b)
        g.dist, g._next = _shortest_paths(dist)
        g.__dict__.update(_route_tables(self.nodes, self.edges, g.dist, g._next))
        return g

    def _open_ends(self, e: int, point) -> list[int]:
        """The ends of block e reachable from `point` on it (both, unless e is cut)."""
        ends = self._ends[e]
        cut = self._blocks.get(e)
        if cut is None:
            return ends
        t = ((float(point[0]) - self._a[e][0]) * self._ab[e][0]
             + (float(point[1]) - self._a[e][1]) * self._ab[e][1]) / self._len2[e]
        return [ends[0]] if t < cut else [ends[1]]

    def locate(self, point: np.ndarray) -> tuple[int, np.ndarray]:
        """The hallway block nearest to `point` and the point's projection onto it.

        `locate_all`'s arithmetic in plain floats over the blocks that can be nearest
        anywhere in the point's cell (`_edge_cells`); the same block and projection to the
        last bit (tests/test_navigation.py checks it)."""
        e, xy = self._locate_xy(float(point[0]), float(point[1]))
        return e, np.array(xy)

    def _locate_xy(self, x: float, y: float) -> tuple[int, tuple[float, float]]:
        """`locate` of (x, y), the projection as an (x, y) pair."""
        ox, oy, nx, ny = self._cell_grid
        fx, fy = (x - ox) * _EDGE_CELL_INV, (y - oy) * _EDGE_CELL_INV
        if not (0.0 <= fx < nx and 0.0 <= fy < ny):         # off the grid (or NaN)
            e, proj = self.locate_all(np.array([x, y]))
            return e, tuple(proj.tolist())
        best = best_e = best_p = None
        i, j = int(fx), int(fy)
        cell = self._edge_rows_of[i][j]
        if cell is None:                                    # its tile not built yet
            cell = self._edge_cell(i, j)
        for e, ax, ay, abx, aby, len2 in cell:
            t = ((x - ax) * abx + (y - ay) * aby) / len2
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            px, py = ax + t * abx, ay + t * aby
            d2 = (px - x) * (px - x) + (py - y) * (py - y)
            if best is None or d2 < best:
                best, best_e, best_p = d2, e, (px, py)
        return best_e, best_p

    def locate_all(self, point: np.ndarray) -> tuple[int, np.ndarray]:
        """`locate` over every hallway block, vectorised (the reference form)."""
        t = np.clip(np.einsum("ij,ij->i", point - self._a, self._ab) / self._len2, 0.0, 1.0)
        proj = self._a + t[:, None] * self._ab
        e = int(np.argmin(np.einsum("ij,ij->i", proj - point, proj - point)))
        return e, proj[e]

    def visible(self, a: Sequence[float], b: Sequence[float]) -> bool:
        """Whether the straight segment from a to b (m) misses every box (the slab test,
        `geometry.segment_clear`, compiled: `kernels.segment_clear`)."""
        return kernels.segment_clear(float(a[0]), float(a[1]), float(b[0]), float(b[1]),
                                     self._box_array)

    def node_path(self, a: int, b: int) -> list[int]:
        path, nxt = [a], self._next_rows
        while path[-1] != b:
            path.append(nxt[path[-1]][b])
        return path

    def route(self, start: Sequence[float], goal: Sequence[float], waypoints: bool = True
              ) -> tuple[float, list[tuple[float, float]] | None]:
        """Path length (m) and waypoints (intersections then `goal`'s projection onto its
        block, as (x, y) pairs) from start to goal; with `waypoints` false, the length and
        None (the same length, without building the list).

        Plain floats: the start and goal are projected onto their hallway blocks (`locate`),
        and the length is the shortest over the pairs of block ends of start to end, end to
        end (`dist`) and end to goal."""
        es, (sx, sy) = self._locate_xy(float(start[0]), float(start[1]))
        eg, pg, to_goal = self._goal_side(goal)
        if self._blocks:
            return self._route_around(es, sx, sy, eg, pg, to_goal, waypoints)
        if es == eg:
            return _norm2(pg[0] - sx, pg[1] - sy), [pg] if waypoints else None
        return self._best_route(self._ends[es], sx, sy, self._ends[eg], pg, to_goal,
                                waypoints)

    def _best_route(self, starts, sx, sy, goals, pg, to_goal, waypoints=True):
        """The shortest route from (sx, sy) on its block through one of `starts` (block ends)
        and one of `goals` to `pg` (`to_goal`: each goal end's distance to it); none:
        (inf, [pg]). Without `waypoints`: (length, None)."""
        nodes, dist = self._node_xy, self._dist_rows
        best, best_pair = math.inf, None
        for a in starts:
            ax, ay = nodes[a]
            from_start = _norm2(sx - ax, sy - ay)
            row = dist[a]
            for b in goals:
                length = from_start + row[b] + to_goal[b]
                if length < best:
                    best, best_pair = length, (a, b)
        if not waypoints:
            return best, None
        if best_pair is None:
            return math.inf, [pg]
        return best, [nodes[n] for n in self.node_path(*best_pair)] + [pg]

    def _route_around(self, es, sx, sy, eg, pg, to_goal, waypoints=True):
        """`route` on a graph with cut blocks (`without`). No route: (inf, [goal])."""
        starts, goals = self._open_ends(es, (sx, sy)), self._open_ends(eg, pg)
        if es == eg and (es not in self._blocks or starts == goals):
            return _norm2(pg[0] - sx, pg[1] - sy), [pg] if waypoints else None
        return self._best_route(starts, sx, sy, goals, pg, to_goal, waypoints)

    def _goal_side(self, goal) -> tuple[int, tuple[float, float], dict]:
        """The goal's hallway block, its projection and the distance from each end of the
        block to it; kept per goal (a courier plans to the same goal many times)."""
        key = (float(goal[0]), float(goal[1]))
        side = self._goals.get(key)
        if side is None:
            eg, pg = self._locate_xy(*key)
            side = self._goals[key] = (eg, pg, {
                b: _norm2(self._node_xy[b][0] - pg[0], self._node_xy[b][1] - pg[1])
                for b in self._ends[eg]})
        return side


def route_length(position: Sequence[float], waypoints: Sequence[Sequence[float]]) -> float:
    """Length (m) of the polyline from `position` through `waypoints`: the readable form of
    `kernels.polyline_length`, which the re-planner calls, and its test."""
    points = np.array([position, *waypoints], dtype=float)
    step = points[1:] - points[:-1]
    return float(np.hypot(step[:, 0], step[:, 1]).sum())


def turn_rate(yaw: float, position: np.ndarray, waypoint: np.ndarray,
              obstacles_local: np.ndarray, p: HeadingParams, target_weight: float = 1.0
              ) -> float:
    """dphi/dt (rad/s) of the heading dynamics, clipped to the maximum turn rate.

    Args:
      yaw: heading phi (rad, world frame).
      position: (2,) courier position (m, world).
      waypoint: (2,) the attractor (m, world).
      obstacles_local: (K, 2) nearest obstacle points in the courier frame (m), an array or
        a list of (x, y) pairs.
      target_weight: |w_tar| in [0, 1] (1 in free space; see `target_weight`).

    Plain-float arithmetic: with a handful of obstacles it is several times cheaper than
    NumPy on arrays this small, and this runs at every control tick.
    """
    psi_tar = math.atan2(waypoint[1] - position[1], waypoint[0] - position[0])
    delta_tar = yaw - psi_tar
    # Behind the courier sin() fades to 0 at the attractor's unstable point; full strength
    # there turns the courier around promptly instead of letting it drift on.
    sin_tar = math.sin(delta_tar)
    if math.cos(delta_tar) < 0.0:
        sin_tar = math.copysign(1.0, sin_tar)
    f_tar = -target_weight * p.attractor_strength * sin_tar
    f_obs = 0.0
    radius = p.robot_radius
    h1, margin = p.repeller_window, p.repeller_window_margin
    points = obstacles_local.tolist() if isinstance(obstacles_local, np.ndarray) else obstacles_local
    for x, y in points:
        d = max(math.hypot(x, y), radius * 1.001)
        dpsi = math.asin(radius / d)
        # cos(phi - psi_i) = x / d; far outside the angular window W_i < 3e-4 (skip it).
        window_arg = h1 * (x / d - math.cos(2.0 * dpsi + margin))
        if window_arg < -4.0:
            continue
        delta = -math.atan2(y, x)                      # phi - psi_i
        repel = (delta / dpsi) * math.exp(1.0 - abs(delta) / dpsi)
        window = 0.5 * (math.tanh(window_arg) + 1.0)
        f_obs += repel * window * math.exp(-(d - radius) / p.repeller_range)
    rate = p.heading_gain * (f_tar + p.repeller_weight * f_obs)
    return min(p.max_turn_rate, max(-p.max_turn_rate, rate))


def heading_command(yaw: float, position: np.ndarray, waypoint: np.ndarray,
                    obstacles_local: np.ndarray, p: HeadingParams, dt: float,
                    substeps: int, target_weight: float = 1.0) -> float:
    """The turn rate (rad/s) to hold for one control tick of `dt` seconds.

    The heading dynamics (`turn_rate`) are integrated from the measured yaw over the tick in
    `substeps` Euler steps (obstacle and waypoint bearings held fixed in the world frame), and
    the command is the mean rate: a long control tick then follows the same dynamics as a
    short one, where a single step of steep repellers would overshoot.

    `reference_heading_command` is that integration the plain way (`turn_rate` at every
    sub-step); this is its compiled form (`kernels.heading_command`), the same arithmetic to
    the last bit (tests/test_navigation.py).
    """
    if substeps <= 1:
        return turn_rate(yaw, position, waypoint, obstacles_local, p, target_weight)
    return kernels.heading_command(
        yaw, float(position[0]), float(position[1]), float(waypoint[0]), float(waypoint[1]),
        np.asarray(obstacles_local, dtype=float).reshape(-1, 2), heading_array(p), dt,
        substeps, target_weight)


def heading_array(p: HeadingParams) -> np.ndarray:
    """`p`'s fields in the layout of `kernels.heading_command`'s parameter array."""
    return np.array([getattr(p, name) for name in kernels.PARAMS], dtype=float)


def reference_heading_command(yaw: float, position: np.ndarray, waypoint: np.ndarray,
                              obstacles_local: np.ndarray, p: HeadingParams, dt: float,
                              substeps: int, target_weight: float = 1.0) -> float:
    """`heading_command` the plain way (slow; the tests check the fast one against it):
    each sub-step rotates the world-fixed obstacle points into the integrated heading's frame
    and evaluates `turn_rate` there."""
    h = dt / substeps
    phi = yaw
    c, s = math.cos(yaw), math.sin(yaw)
    world = [(c * x - s * y, s * x + c * y) for x, y in np.asarray(obstacles_local).tolist()]
    for _ in range(substeps):
        c, s = math.cos(phi), math.sin(phi)
        local = [(c * x + s * y, -s * x + c * y) for x, y in world]
        phi += h * turn_rate(phi, position, waypoint, local, p, target_weight)
    return (phi - yaw) / dt


def forward_speed(free_ahead: float, free_behind: float, p: SpeedParams) -> float:
    """The forward speed (m/s; negative backs off) for the free distances (m) ahead and
    behind the courier's footprint."""
    upper = min(p.speed, (free_ahead - p.stop_distance) / p.braking_time)
    room = (p.stop_distance - free_behind) / p.braking_time   # the least the room behind allows
    if upper >= room:
        return max(upper, -p.reverse_speed)
    return max(0.5 * (upper + room), -p.reverse_speed)        # boxed in: split the difference


def target_weight(speed: float, p: SpeedParams) -> float:
    """|w_tar|: the attractor's weight, the allowed speed as a fraction of the free speed,
    in [0, 1]. In free space it is 1 (the fixed weights of the paper's navigation); where the
    way ahead is blocked it is 0 and the repellers alone turn the courier (competing weights,
    as in Large, Christensen & Bajcsy 1999): a waypoint straight behind an obstacle cannot hold
    the courier facing the obstacle at a standstill."""
    return min(1.0, max(0.0, speed / p.speed))


def wheel_speeds(speed: float, omega: float, p: HeadingParams) -> tuple[float, float]:
    """Differential drive: (left, right) wheel speeds (rad/s) for (v m/s, omega rad/s)."""
    half = 0.5 * omega * p.axle_track
    lim = p.wheel_speed_limit
    left = min(lim, max(-lim, (speed - half) / p.wheel_radius))
    right = min(lim, max(-lim, (speed + half) / p.wheel_radius))
    return left, right


class Navigator:
    """The deliberative path planner and the reactive heading and speed control, per tick.

    Follows the shortest hallway route to a goal, re-planned every `replan_every` ticks with
    hysteresis; a new goal (a new mode, an interruption) plans at once.
    """

    def __init__(self, graph: HallwayGraph, heading: HeadingParams, speed: SpeedParams,
                 dt: float, substeps: int, waypoint_radius: float, replan_every: int,
                 hysteresis: float):
        self.graph, self.heading, self.speed = graph, heading, speed
        self.dt, self.substeps = dt, substeps
        self.waypoint_radius, self.replan_every, self.hysteresis = (
            waypoint_radius, replan_every, hysteresis)
        self._heading_array = heading_array(heading)
        self._drive_array = np.array([speed.speed, speed.stop_distance, speed.braking_time,
                                      speed.reverse_speed, heading.axle_track,
                                      heading.wheel_radius, heading.wheel_speed_limit])
        self.reset()

    def reset(self) -> None:
        self.route: list[tuple[float, float]] = []
        self.goal: tuple[float, float] | None = None
        self._ticks = 0
        self.braking_ticks = 0   # ticks below the free speed (the speed bound acting)

    def _follow(self, route: list[tuple[float, float]], origin=None) -> None:
        """Follows `route` (waypoints, m): `route` ahead, `_route_xy[_passed:]` the same
        as an array; `origin`: where the courier was when it was planned."""
        self.route, self._route_xy, self._passed = route, np.array(route), 0
        self._origin = origin

    def forget_route(self) -> None:
        """Plans anew on the next tick (the goal may be the same)."""
        self.route = []

    def pass_waypoint(self) -> None:
        """Counts the route's next waypoint as passed (the courier is within the waypoint
        radius of it; or, `at_rest.pass_covered_waypoint`, a courier at rest stands on it)."""
        self.route.pop(0)
        self._passed += 1

    def wheels(self, pose: np.ndarray, obstacles: np.ndarray, free: np.ndarray,
               goal: np.ndarray, lane: tuple[float, float] | None = None
               ) -> tuple[float, float]:
        """(left, right) wheel speeds (rad/s) for one tick toward `goal` (m, world).

        Args:
          pose: (3,) x, y (m), yaw (rad), world frame.
          obstacles: (K, 2) nearest obstacle points, courier frame (m).
          free: (2,) free distance ahead and behind (m).
          goal: (2,) world frame (m).
          lane: None (the paper's navigation: the attractor is the next waypoint), or
            (offset, lookahead) m: the attractor is the point `lookahead` ahead along the
            line from the last waypoint to the next, `offset` to its right (a lane: several
            couriers, `hdca_mj.agent.traffic`).
        """
        x, y, yaw = pose.tolist()
        return self.steer(x, y, yaw, obstacles, free, (float(goal[0]), float(goal[1])), lane)

    def steer(self, x: float, y: float, yaw: float, obstacles: np.ndarray, free: np.ndarray,
              goal_key: tuple[float, float], lane: tuple[float, float] | None = None
              ) -> tuple[float, float]:
        """`wheels` of the pose (x, y, yaw) and the goal as a pair of floats."""
        position = (x, y)
        self._ticks += 1
        if not self.route or goal_key != self.goal:
            self._follow(self.graph.route(position, goal_key)[1], position)
            self.goal = goal_key
        elif self._ticks % self.replan_every == 0:
            # Re-plan from where the courier is, but keep the route it follows unless the new
            # one is clearly shorter (two equal routes must not take turns at an intersection)
            # or its next waypoint is out of sight (the courier was pushed round a corner).
            # (`route_length` of the route ahead, compiled: `kernels.polyline_length`.)
            # (the new route's waypoints are built only when it is followed)
            length = self.graph.route(position, goal_key, waypoints=False)[0]
            if (length < kernels.polyline_length(x, y, self._route_xy[self._passed:])
                    - self.hysteresis or not self.graph.visible(position, self.route[0])):
                self._follow(self.graph.route(position, goal_key)[1], position)
        route = self.route
        while (len(route) > 1 and math.hypot(route[0][0] - x, route[0][1] - y)
               < self.waypoint_radius):
            self.pass_waypoint()
        if self.substeps > 1:    # forward_speed, target_weight, heading_command, wheel_speeds
            waypoint = route[0] if lane is None else self.lane_point(x, y, *lane)
            left, right, v = kernels.wheel_command(
                yaw, x, y, waypoint[0], waypoint[1], obstacles, free, self._heading_array,
                self._drive_array, self.dt, self.substeps)
        else:
            v = forward_speed(*free.tolist(), self.speed)
            waypoint = route[0] if lane is None else self.lane_point(x, y, *lane)
            left, right = wheel_speeds(v, turn_rate(yaw, position, waypoint, obstacles,
                                                    self.heading, target_weight(v, self.speed)),
                                       self.heading)
        if v < self.speed.speed:
            self.braking_ticks += 1
        return left, right

    def segment(self, x: float, y: float):
        """The line the courier follows: (its start, the next waypoint), m."""
        if self._passed > 0:
            a = tuple(self._route_xy[self._passed - 1].tolist())
        elif self._origin is not None:
            a = self._origin
        else:
            a = (x, y)
        return a, self.route[0]

    def lane_offset(self, x: float, y: float) -> float:
        """How far (m) the courier at (x, y) is right of the line it follows (negative:
        left of it)."""
        (ax, ay), (wx, wy) = self.segment(x, y)
        dx, dy = wx - ax, wy - ay
        length = math.hypot(dx, dy)
        if length < 1e-6:
            return 0.0
        return ((x - ax) * dy - (y - ay) * dx) / length

    def lane_point(self, x: float, y: float, offset: float, lookahead: float
                    ) -> tuple[float, float]:
        """The attractor in a lane (`wheels`' `lane`): `lookahead` m ahead of the courier's
        projection on the line from the last waypoint (or where the route was planned) to
        the next, and `offset` m to the right of it; not beyond the next waypoint along."""
        (ax, ay), (wx, wy) = self.segment(x, y)
        dx, dy = wx - ax, wy - ay
        length = math.hypot(dx, dy)
        if length < 1e-6:
            return wx, wy
        ux, uy = dx / length, dy / length
        s = min(length, (x - ax) * ux + (y - ay) * uy + lookahead)
        return ax + s * ux + offset * uy, ay + s * uy - offset * ux
