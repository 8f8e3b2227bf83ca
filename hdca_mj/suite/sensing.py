"""What a courier's sensors see of the world's boxes: ray and cell geometry (SI units).

The static boxes of a world (blocks, walls, hallway obstacles) and the blockers of world
events standing now are what `obstacle_offset` and `free_distance` measure. `Boxes` holds
them with per-cell candidate tables (a cell of `CELL` x `CELL` metres lists the boxes that
can matter to any point in it), built once per process for each world's boxes and shared by
every episode (`_CELL_TABLES`): building them costs more than a tenth of a run.

The readable forms here are the references of the compiled observation (`kernels.observe`),
which computes the same numbers to the last bit; tests/test_suite.py compares them.
"""
from __future__ import annotations

import math

import numpy as np

from hdca_mj.suite import kernels
from hdca_mj.util.geometry import RADIUS_GROWTH, grown_search, tiles

# free_distance: how far the courier's footprint can drive straight ahead / back before it
# touches a static box, up to this range (m; beyond it the value is the range). A courier's
# speed control needs a few tenths of a metre of it.
FREE_DISTANCE_RANGE = 1.0
CELL = 0.5             # cell size (m) of the nearest-box candidate lists
CELL_INV = 1.0 / CELL
_CELL_TABLES: dict = {}  # (boxes, what) -> per-cell box lists; see Boxes.shared_cells

_TILE_RHO = 4.0        # m, the first search radius of a tile's boxes (util.geometry grows it)


def _rect_gap(r_lo, r_hi, lo, hi):
    """(M,) distance from the rectangle [r_lo, r_hi] to each box [lo, hi] (m)."""
    g = np.maximum(0.0, np.maximum(lo - r_hi, r_lo - hi))
    return np.hypot(g[:, 0], g[:, 1])


def _nearest_keep(c_lo, c_hi, lo, hi, k, with_reach=False):
    """`Boxes.candidate_cells`' test of cells [c_lo, c_hi] (a, b, 2) against boxes [lo, hi]
    (M, 2): keep (a, b, M), and with `with_reach` also each cell's R + 1e-9 (a, b)."""
    c_lo = c_lo[:, :, None, :]                                             # (a, b, 1, 2)
    c_hi = c_hi[:, :, None, :]
    gap = np.maximum(0.0, np.maximum(lo - c_hi, c_lo - hi))
    near = np.hypot(gap[..., 0], gap[..., 1])                              # (a, b, M)
    far = np.zeros_like(near)
    # Each corner's offset to its nearest point of each box, one axis at a time (the same
    # elementwise clip and difference as on the (x, y) pairs).
    off_x = [_clip(cx, lo[:, 0], hi[:, 0]) - cx for cx in (c_lo[..., 0], c_hi[..., 0])]
    off_y = [_clip(cy, lo[:, 1], hi[:, 1]) - cy for cy in (c_lo[..., 1], c_hi[..., 1])]
    for ox in off_x:
        for oy in off_y:
            far = np.maximum(far, np.hypot(ox, oy))
    reach = np.partition(far, k - 1, axis=-1)[..., k - 1:k] + 1e-9          # rounding
    keep = near <= reach
    return (keep, reach[..., 0]) if with_reach else keep


# The clip ufunc (np.clip's wrapper costs more than the clipping itself).
_clip = (getattr(np, "_core", None) or np.core).umath.clip


def ray_to_rounded_boxes(x, y, ux, uy, boxes, r, limit):
    """Least s in [0, limit] where the circle of radius r at (x, y) + s (ux, uy) touches one
    of the axis-aligned `boxes` (lo x, lo y, hi x, hi y, index); `limit` if none; 0 if it
    touches at s = 0."""
    best = limit
    for lx, ly, hx, hy, _ in boxes:
        dx = lx - x if x < lx else (x - hx if x > hx else 0.0)
        dy = ly - y if y < ly else (y - hy if y > hy else 0.0)
        if dx * dx + dy * dy <= r * r:
            return 0.0
        if dx > r + best or dy > r + best:
            continue
        # The two rectangles of the rounded box, then its four corner circles.
        for ax0, ay0, ax1, ay1 in ((lx - r, ly, hx + r, hy), (lx, ly - r, hx, hy + r)):
            t0, t1 = 0.0, best
            for p, u, lo, hi in ((x, ux, ax0, ax1), (y, uy, ay0, ay1)):
                if u == 0.0:
                    if not lo <= p <= hi:
                        t0, t1 = 1.0, 0.0
                        break
                    continue
                a, b = (lo - p) / u, (hi - p) / u
                if a > b:
                    a, b = b, a
                t0, t1 = max(t0, a), min(t1, b)
                if t0 > t1:
                    break
            if t0 <= t1:
                best = t0
        for cx, cy in ((lx, ly), (lx, hy), (hx, ly), (hx, hy)):
            ox, oy = x - cx, y - cy
            b = ox * ux + oy * uy
            disc = b * b - (ox * ox + oy * oy - r * r)
            if disc >= 0.0:
                t = -b - math.sqrt(disc)
                if 0.0 <= t < best:
                    best = t
    return best


def rays_both_ways(x, y, ux, uy, boxes, r, limit):
    """(ahead, behind): `ray_to_rounded_boxes` along (ux, uy) and along (-ux, -uy), in one
    pass over the boxes, to the last bit the same numbers: reversing the ray negates each
    slab's entry and exit parameters and the circle term b exactly (IEEE negation), so the
    backward ray's arithmetic is the forward one's with signs flipped; each direction keeps
    its own `best` and its own pruning, as two calls would."""
    ahead = behind = limit
    rr = r * r
    for lx, ly, hx, hy, _ in boxes:
        dx = lx - x if x < lx else (x - hx if x > hx else 0.0)
        dy = ly - y if y < ly else (y - hy if y > hy else 0.0)
        if dx * dx + dy * dy <= rr:
            return 0.0, 0.0
        # The box's extent across and along the ray's line (box centre offset (ex, ey), half
        # sizes (wx, wy)): the centre's path meets the box grown by r only where |across| <= r,
        # at t within [along - spread - r, along + spread + r]. Boxes that cannot give a t in
        # [0, best) are skipped (1e-9: rounding), which changes no result.
        ex, ey = 0.5 * (lx + hx) - x, 0.5 * (ly + hy) - y
        wx, wy = 0.5 * (hx - lx), 0.5 * (hy - ly)
        if abs(ex * uy - ey * ux) - (wx * abs(uy) + wy * abs(ux)) > r + 1e-9:
            continue
        along, spread = ex * ux + ey * uy, wx * abs(ux) + wy * abs(uy) + r + 1e-9
        fwd = (not (dx > r + ahead or dy > r + ahead)
               and along + spread >= 0.0 and along - spread <= ahead)
        bwd = (not (dx > r + behind or dy > r + behind)
               and spread - along >= 0.0 and -along - spread <= behind)
        if not (fwd or bwd):
            continue
        for ax0, ay0, ax1, ay1 in ((lx - r, ly, hx + r, hy), (lx, ly - r, hx, hy + r)):
            # Per axis the forward entry/exit [a, b]; backward it is [-b, -a].
            lo_f, hi_f, lo_b, hi_b, hit = 0.0, ahead, 0.0, behind, True
            for p, u, lo, hi in ((x, ux, ax0, ax1), (y, uy, ay0, ay1)):
                if u == 0.0:
                    if not lo <= p <= hi:
                        hit = False
                        break
                    continue
                a, b = (lo - p) / u, (hi - p) / u
                if a > b:
                    a, b = b, a
                lo_f, hi_f = max(lo_f, a), min(hi_f, b)
                lo_b, hi_b = max(lo_b, -b), min(hi_b, -a)
            if hit:
                if fwd and lo_f <= hi_f:
                    ahead = lo_f
                if bwd and lo_b <= hi_b:
                    behind = lo_b
        for cx, cy in ((lx, ly), (lx, hy), (hx, ly), (hx, hy)):
            ox, oy = x - cx, y - cy
            b = ox * ux + oy * uy
            disc = b * b - (ox * ox + oy * oy - rr)
            if disc >= 0.0:
                root = math.sqrt(disc)
                t = -b - root
                if fwd and 0.0 <= t < ahead:
                    ahead = t
                t = b - root
                if bwd and 0.0 <= t < behind:
                    behind = t
    return ahead, behind


def sqnorm(v):
    """Squared norm over the last axis."""
    return np.vecdot(v, v) if hasattr(np, "vecdot") else np.einsum("...i,...i->...", v, v)


_WORLDS: dict = {}   # the manifest text of a model -> its World


class Boxes:
    """The boxes a courier's sensors see: a world's static boxes, given by their centres
    (M, 2), rotations (M, 2, 2) and half sizes (M, 2) in the floor plane, and the blockers of
    world events standing now (`event_boxes`, set by `Physics.set_event_blockers`).

    `tuples` lists the static boxes as (lo x, lo y, hi x, hi y, index), or is None when some
    box is rotated (then the slower vectorised forms run). `footprint_radius` (m) is the
    courier's footprint circle, for `free_distances`.
    """

    def __init__(self, center, rot, half, footprint_radius):
        self.center, self.rot, self.half = center, rot, half
        self.lo = self.center - self.half
        self.hi = self.center + self.half
        self.axis_aligned = bool(np.allclose(self.rot, np.eye(2), atol=1e-12))
        self.footprint_radius = footprint_radius
        self.tuples = (
            [tuple(lo) + tuple(hi) + (i,) for i, (lo, hi) in
             enumerate(zip(self.lo.tolist(), self.hi.tolist()))]
            if self.axis_aligned else None)
        self.key = (tuple(self.tuples) if self.tuples is not None else None, CELL)
        self.cell_origin = self.lo.min(axis=0).tolist()
        self.cell_count = np.ceil((self.hi.max(axis=0) - self.lo.min(axis=0))
                                  / CELL).astype(int).tolist()
        self._nearest_cells = {}
        self._within_cells = None
        self.event_boxes = []

    def candidate_cells(self, k_nearest):
        """`cells[ix][iy]`: the boxes that can be among the K nearest to any point of that cell.

        The boxes' bounding box is cut into CELL x CELL squares. For a cell C and a box b,
        let lo(b) / hi(b) be the least / greatest distance from a point of C to b (hi at a
        corner of C: the distance to a box is convex), and R the K-th smallest hi. Every point
        of C has K boxes within R, so a box with lo(b) > R is farther than K others from every
        point of C: dropping it changes nothing, ties included. Boxes keep their order.

        Built per tile (util.geometry.tiles) against the boxes near the tile only (a box
        whose gap to the tile exceeds rho cannot be kept, nor among the K nearest, in a cell
        whose R is within rho; rho grows until every cell's R is): the same lists as
        `candidate_cells_reference` (every cell against every box), at a cost that grows
        with the floor, not with floor x boxes.
        """
        k = max(1, min(k_nearest, len(self.tuples)))
        c_lo, c_hi = self._cell_bounds()
        lo, hi = self.lo, self.hi
        out = [[None] * self.cell_count[1] for _ in range(self.cell_count[0])]
        start = _TILE_RHO
        for i0, i1, j0, j1 in tiles(*self.cell_count):
            t_lo, t_hi = c_lo[i0:i1, j0:j1], c_hi[i0:i1, j0:j1]
            gap = _rect_gap(t_lo[0, 0], t_hi[-1, -1], lo, hi)
            # From the previous tile's radius: neighbours are alike.
            sub, keep, rho = grown_search(
                gap, start, 1e-6, k, lambda: _nearest_keep(t_lo, t_hi, lo, hi, k),
                lambda s: _nearest_keep(t_lo, t_hi, lo[s], hi[s], k, True))
            start = max(_TILE_RHO, rho / RADIUS_GROWTH)
            # Every cell's kept boxes at once: nonzero runs cell by cell, boxes ascending.
            cell_a, cell_b, kept = np.nonzero(keep)
            width = j1 - j0
            ends = np.cumsum(np.bincount(cell_a * width + cell_b,
                                         minlength=(i1 - i0) * width)).tolist()
            boxes = sub[kept].tolist()
            lo_end = 0
            for c, hi_end in enumerate(ends):
                out[i0 + c // width][j0 + c % width] = [self.tuples[m]
                                                        for m in boxes[lo_end:hi_end]]
                lo_end = hi_end
        return out

    def candidate_cells_reference(self, k_nearest):
        """`candidate_cells` by every cell against every box (the brute-force form; tests
        compare the two)."""
        k = max(1, min(k_nearest, len(self.tuples)))
        c_lo, c_hi = self._cell_bounds()
        keep = _nearest_keep(c_lo, c_hi, self.lo, self.hi, k)
        nx, ny = self.cell_count
        return [[[b for b, kept in zip(self.tuples, keep[i, j]) if kept]
                 for j in range(ny)] for i in range(nx)]

    def _cell_bounds(self):
        """(nx, ny, 2) lower and upper corners of the cells."""
        nx, ny = self.cell_count
        ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        c_lo = np.stack([ix, iy], axis=-1) * CELL + self.cell_origin          # (nx, ny, 2)
        return c_lo, c_lo + CELL

    def cells_within(self, reach):
        """`cells[ix][iy]`: the boxes within `reach` of some point of that cell.

        Per tile of cells against the boxes within `reach` of the tile (no other box can be
        within reach of its cells); each survivor gets `cells_within_reference`'s test (its
        arithmetic, in NumPy, with the rare case within 1e-9 of the bound decided by the
        reference's own expression), so the lists are the same, in box order."""
        c_lo, _ = self._cell_bounds()
        lo, hi = self.lo, self.hi
        out = [[None] * self.cell_count[1] for _ in range(self.cell_count[0])]
        r2 = reach ** 2
        for i0, i1, j0, j1 in tiles(*self.cell_count):
            t_lo = c_lo[i0:i1, j0:j1]
            gap = _rect_gap(t_lo[0, 0], t_lo[-1, -1] + CELL, lo, hi)
            sub = np.flatnonzero(gap <= reach + 1e-6)
            lx, ly = t_lo[..., 0:1], t_lo[..., 1:2]                           # (a, b, 1)
            bl, bh = lo[sub], hi[sub]
            gx = np.maximum(np.maximum(bl[:, 0] - (lx + CELL), lx - bh[:, 0]), 0.0)
            gy = np.maximum(np.maximum(bl[:, 1] - (ly + CELL), ly - bh[:, 1]), 0.0)
            d2 = gx * gx + gy * gy
            keep = d2 <= r2 - 1e-9
            for a, b, n in np.argwhere(~keep & (d2 <= r2 + 1e-9)).tolist():
                keep[a, b, n] = self._within(int(sub[n]), i0 + a, j0 + b, reach)
            # Every cell's boxes at once: nonzero runs cell by cell, boxes ascending.
            cell_a, cell_b, kept = np.nonzero(keep)
            width = j1 - j0
            ends = np.cumsum(np.bincount(cell_a * width + cell_b,
                                         minlength=(i1 - i0) * width)).tolist()
            boxes = sub[kept].tolist()
            lo_end = 0
            for c, hi_end in enumerate(ends):
                out[i0 + c // width][j0 + c % width] = [self.tuples[m]
                                                        for m in boxes[lo_end:hi_end]]
                lo_end = hi_end
        return out

    def _within(self, m, i, j, reach):
        """The reference's test of box m and cell (i, j)."""
        b = self.tuples[m]
        lx = self.cell_origin[0] + i * CELL
        ly = self.cell_origin[1] + j * CELL
        return (max(b[0] - (lx + CELL), lx - b[2], 0.0) ** 2
                + max(b[1] - (ly + CELL), ly - b[3], 0.0) ** 2 <= reach ** 2)

    def cells_within_reference(self, reach):
        """`cells_within` by every cell against every box (the brute-force form)."""
        nx, ny = self.cell_count
        out = []
        for i in range(nx):
            column = []
            for j in range(ny):
                lx = self.cell_origin[0] + i * CELL
                ly = self.cell_origin[1] + j * CELL
                column.append([b for b in self.tuples
                               if max(b[0] - (lx + CELL), lx - b[2], 0.0) ** 2
                               + max(b[1] - (ly + CELL), ly - b[3], 0.0) ** 2 <= reach ** 2])
            out.append(column)
        return out

    def shared_cells(self, what, build):
        """Per-cell box lists, built once per process for each world (its boxes) and `what`:
        building them costs more than a tenth of a run, and every episode of every run in
        the same world needs the same ones. Immutable (tuples), so nothing is shared that a
        run could change."""
        key = (self.key, what)
        cells = _CELL_TABLES.get(key)
        if cells is None:
            cells = _CELL_TABLES[key] = tuple(tuple(tuple(cell) for cell in column)
                                              for column in build())
        return cells

    def box_offsets(self, points):
        """World-frame vectors (P, M, 2) from each point to the nearest point of each box."""
        p = points[:, None, :]
        if self.axis_aligned:
            off = _clip(p, self.lo, self.hi)                   # nearest point
            off -= p
            return off
        d = p - self.center                                          # (P, M, 2)
        r = self.rot                                                 # (M, 2, 2)
        local = np.einsum("pmj,mji->pmi", d, r)                           # R^T d
        delta = _clip(local, -self.half, self.half) - local
        return np.einsum("mij,pmj->pmi", r, delta)                        # R (clamp - local)

    def nearest_offsets(self, x, y, c, s, k_nearest):
        """Flat [x0, y0, x1, y1, ...]: offsets from the point (x, y) to the nearest points of
        the K nearest static boxes, nearest first, in the frame of heading (cos, sin) = (c, s).

        Equally near boxes keep the `world_map` order. One pass over the boxes in scalar Python
        (the boxes are axis-aligned; otherwise one vectorised pass over rotated boxes).
        """
        if self.tuples is None:
            off = self.box_offsets(np.array([[x, y]]))[0]
            near = [(dx * dx + dy * dy, i, dx, dy)
                    for i, (dx, dy) in enumerate(off.tolist())]
        else:
            cells = self._nearest_cells.get(k_nearest)
            if cells is None:
                cells = self._nearest_cells[k_nearest] = self.shared_cells(
                    ("nearest", k_nearest), lambda: self.candidate_cells(k_nearest))
            fx = (x - self.cell_origin[0]) * CELL_INV
            fy = (y - self.cell_origin[1]) * CELL_INV
            nx, ny = self.cell_count
            boxes = (cells[int(fx)][int(fy)] if 0.0 <= fx < nx and 0.0 <= fy < ny
                     else self.tuples)       # outside the boxes' grid (or NaN): every box
            if self.event_boxes:                 # blockers standing now (world events)
                boxes = list(boxes) + self.event_boxes
            near = []
            for lx, ly, hx, hy, i in boxes:
                dx = lx - x if x < lx else (hx - x if x > hx else 0.0)
                dy = ly - y if y < ly else (hy - y if y > hy else 0.0)
                near.append((dx * dx + dy * dy, i, dx, dy))
        near.sort()
        out = []
        for _, _, dx, dy in near[:k_nearest]:
            out += (dx * c + dy * s, dy * c - dx * s)      # R(yaw)^T (dx, dy)
        return out

    def free_distances(self, x, y, c, s):
        """[ahead, behind]: how far the footprint circle at (x, y) can move along the heading
        (cos, sin) = (c, s), forward and backward, before it touches a static box; capped at
        FREE_DISTANCE_RANGE, 0 where it touches already.

        Exact for the circle: the ray of its centre against each box grown by the radius (a
        rounded box: two grown rectangles and four corner circles); a rotated box in its own
        frame.
        """
        r = self.footprint_radius
        if self.tuples is None:                       # some box is rotated
            out = [FREE_DISTANCE_RANGE, FREE_DISTANCE_RANGE]
            for centre, rot, half in zip(self.center.tolist(), self.rot.tolist(),
                                         self.half.tolist()):
                dx, dy = x - centre[0], y - centre[1]          # R^T (p - c), R^T u
                px, py = rot[0][0] * dx + rot[1][0] * dy, rot[0][1] * dx + rot[1][1] * dy
                ux, uy = rot[0][0] * c + rot[1][0] * s, rot[0][1] * c + rot[1][1] * s
                box = [(-half[0], -half[1], half[0], half[1], 0)]
                out = [min(out[0], ray_to_rounded_boxes(px, py, ux, uy, box, r, out[0])),
                       min(out[1], ray_to_rounded_boxes(px, py, -ux, -uy, box, r, out[1]))]
            return out
        if self._within_cells is None:
            reach = FREE_DISTANCE_RANGE + self.footprint_radius
            self._within_cells = self.shared_cells(("within", reach),
                                                   lambda: self.cells_within(reach))
        fx = (x - self.cell_origin[0]) * CELL_INV
        fy = (y - self.cell_origin[1]) * CELL_INV
        nx, ny = self.cell_count
        boxes = (self._within_cells[int(fx)][int(fy)] if 0.0 <= fx < nx and 0.0 <= fy < ny
                 else self.tuples)
        if self.event_boxes:                     # blockers standing now (world events)
            boxes = list(boxes) + self.event_boxes
        return rays_both_ways(x, y, c, s, boxes, r, FREE_DISTANCE_RANGE)

    def kernel_arrays(self, k_nearest):
        """The boxes and the per-cell candidate lists of `nearest_offsets` (K) and
        `free_distances`, as the flat arrays of `kernels.observe` (built once per process
        for each world, like the lists)."""
        if self._nearest_cells.get(k_nearest) is None:
            self._nearest_cells[k_nearest] = self.shared_cells(
                ("nearest", k_nearest), lambda: self.candidate_cells(k_nearest))
        if self._within_cells is None:
            reach = FREE_DISTANCE_RANGE + self.footprint_radius
            self._within_cells = self.shared_cells(("within", reach),
                                                   lambda: self.cells_within(reach))
        key = (self.key, "flat", k_nearest)
        flat = _CELL_TABLES.get(key)
        if flat is None:
            boxes = np.array([b[:4] for b in self.tuples], dtype=np.float64)
            flat = _CELL_TABLES[key] = (
                boxes, float(self.cell_origin[0]), float(self.cell_origin[1]), CELL_INV,
                int(self.cell_count[0]), int(self.cell_count[1]),
                *kernels.flat_cells(self._nearest_cells[k_nearest]),
                *kernels.flat_cells(self._within_cells))
        return flat

    def clearance_at(self, points):
        """(P,) distance from the footprint circle at each (x, y) point to any static box, m."""
        off = self.box_offsets(np.asarray(points, dtype=float).reshape(-1, 2))
        return np.sqrt(sqnorm(off).min(axis=1)) - self.footprint_radius
