"""Generated worlds: square-grid offices of any size, written as an MJCF and a manifest.

`grid_world(n_rows, n_cols, ...)` lays out the office's pattern at any size: intersections
`pitch` apart (row 0 north, column 0 west; x = pitch c, y = pitch (n_rows - 1 - r)), joined
by hallways `hallway_width` wide, office blocks (static boxes) filling the squares between
hallways, outer walls 0.2 m thick with their inner faces half a hallway beyond the outer
intersections. The office's five targets (in its manifest's order, with its errands and
labels) and three hallway obstacles sit at the office's positions scaled to the grid
(a 4 x 4 grid with the defaults is the office's geometry), so the shipped office domain
(tasks/office_errands.toml) runs on any generated world. Each target is a site on a block
or wall face; its approach point is on the hallway centre line in front of it, half a
hallway away (within the 1.2 m service radius for hallways up to 2.4 m wide).

`closed_fraction` of the hallway segments are closed (a block across the hallway, as the
clinic's `block_closed`), drawn from `seed`, never one with a target or an obstacle and
never one whose closing would disconnect the hallway graph; the manifest leaves them out.

With `random_targets` the five targets are placed at random instead, from `seed` (a stream
of its own: the closed hallways of a seed are the same with or without it): each on its own
hallway segment, drawn without replacement, at a fraction along it uniform in
[TARGET_FRACTION, 1 - TARGET_FRACTION] (clear of the intersections: a site on a block face),
on either side; the obstacles then skip the targets' segments, as they do the office's.

Names: intersections `I{r}{c}` (and blocks `block_{r}{c}`) up to 10 x 10 intersections, as
the shipped worlds; beyond, `I{r:02d}_{c:02d}` (as many digits as the largest index needs),
unambiguous at any size. The same arguments write the same files, byte for byte.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from hdca_mj.util.resources import data_dir

_WALL = 0.1            # m, half the outer walls' thickness
_OBSTACLE = 0.2        # m, half an obstacle's side (the office's)
_SERVICE_RADIUS = 1.2  # m, the default service radius: an approach point lies within it
# Random targets (`random_targets`): the least fraction of a segment between a target and
# either intersection. 0.3 of the default 6 m pitch is 1.8 m from an intersection's centre,
# 0.8 m beyond the 2 m hallway's edge: the site is on a block face, and its approach point on
# the segment, not in the intersection where turning couriers cross.
TARGET_FRACTION = 0.3
_TARGET_STREAM = 1     # the seed's second stream: the closures keep the first


def _namer(n_rows: int, n_cols: int):
    if n_rows <= 10 and n_cols <= 10:
        return lambda r, c: f"{r}{c}"
    d = len(str(max(n_rows, n_cols) - 1))
    return lambda r, c: f"{r:0{d}d}_{c:0{d}d}"


def _scaled_row(r: int, n: int) -> int:
    """The office's intersection index r (of 4) on a side of n intersections."""
    return int(round(r * (n - 1) / 3))


def _scaled_segment(s: int, n: int) -> int:
    """The office's segment index s (of 3, between intersections s and s + 1) on a side of
    n intersections (n - 1 segments)."""
    return int(round(s * (n - 2) / 2))


def _connected(n_nodes: int, segments) -> bool:
    parent = list(range(n_nodes))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    groups = n_nodes
    for a, b in segments:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[ra] = rb
            groups -= 1
    return groups == 1


def _num(v: float) -> str:
    """A coordinate for the files: shortest repr, no '-0.0'."""
    v = float(v) + 0.0
    return repr(int(v)) if v == int(v) and abs(v) < 1e15 else repr(v)


def grid_world(n_rows: int, n_cols: int, pitch: float = 6.0, hallway_width: float = 2.0,
               closed_fraction: float = 0.0, seed: int = 0, out_dir: "str | Path" = ".",
               name: str | None = None, random_targets: bool = False) -> Path:
    """Writes a generated grid office (NAME.xml and NAME.world.toml in `out_dir`, NAME by
    default `grid{n_rows}x{n_cols}` with `_s{seed}` when hallways are closed) and returns
    the manifest's path (`hdca_mj.suite.world.load_world` takes it; so does every command's
    `--world`).

    Args:
      n_rows, n_cols: intersections north-south and west-east (each at least 2).
      pitch: m between neighbouring intersections (more than `hallway_width`).
      hallway_width: m, at most 2.4 (the targets are served from the hallway centre line).
      closed_fraction: in [0, 1), the share of hallway segments to close (as many as keep
        the graph connected and leave the targets' and obstacles' hallways open).
      seed: draws the closed hallways (and, with `random_targets`, the targets).
      random_targets: the targets on random hallway segments (see the module docstring)
        instead of the office's places scaled; the name gains `_rt`.
    Raises ValueError on arguments outside these ranges (one line).
    """
    n_rows, n_cols, seed = int(n_rows), int(n_cols), int(seed)
    pitch, w, closed_fraction = float(pitch), float(hallway_width), float(closed_fraction)
    if n_rows < 2 or n_cols < 2:
        raise ValueError(f"grid world: {n_rows} x {n_cols} intersections; at least 2 x 2")
    if not 0 < w <= 2 * _SERVICE_RADIUS:
        raise ValueError(f"grid world: hallway width {w:g} m; in (0, {2 * _SERVICE_RADIUS:g}]")
    if not pitch > w + 0.5:
        raise ValueError(f"grid world: pitch {pitch:g} m; more than the hallway width "
                         f"+ 0.5 m ({w + 0.5:g})")
    if not 0.0 <= closed_fraction < 1.0:
        raise ValueError(f"grid world: closed fraction {closed_fraction:g}; in [0, 1)")
    random_targets = bool(random_targets)
    name = name or (f"grid{n_rows}x{n_cols}"
                    + (f"_s{seed}" if closed_fraction > 0 or random_targets else "")
                    + ("_rt" if random_targets else ""))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tag = _namer(n_rows, n_cols)
    top, right = pitch * (n_rows - 1), pitch * (n_cols - 1)
    half = w / 2
    block_half = (pitch - w) / 2

    def xy(r, c):
        return pitch * c, top - pitch * r

    index = {(r, c): r * n_cols + c for r in range(n_rows) for c in range(n_cols)}
    horizontal = [((r, c), (r, c + 1)) for r in range(n_rows) for c in range(n_cols - 1)]
    vertical = [((r, c), (r + 1, c)) for r in range(n_rows - 1) for c in range(n_cols)]
    segments = horizontal + vertical

    # The office's targets and obstacles, scaled: (segment, site or obstacle position).
    hr = {k: _scaled_row(k, n_rows) for k in range(4)}
    hc = {k: _scaled_row(k, n_cols) for k in range(4)}
    sr = {k: _scaled_segment(k, n_rows) for k in range(3)}
    sc = {k: _scaled_segment(k, n_cols) for k in range(3)}
    office = tomllib.loads((data_dir("assets") / "office.world.toml").read_text())
    # target -> (segment, site (x, y), site half sizes, approach (x, y))

    def on_horizontal(r, c, t, side):       # a site on the face north (+1) / south (-1)
        (x0, y0), (x1, _) = xy(r, c), xy(r, c + 1)
        x = x0 + t * (x1 - x0)
        return ((r, c), (r, c + 1)), (x, y0 + side * half), (0.25, 0.2), (x, y0)

    def on_vertical(r, c, t, side):         # a site on the face east (+1) / west (-1)
        (x0, y0), (_, y1) = xy(r + 1, c), xy(r, c)   # from the southern end
        y = y0 + t * (y1 - y0)
        return ((r, c), (r + 1, c)), (x0 + side * half, y), (0.2, 0.25), (x0, y)

    # The office manifest's targets in file order, each at its office place scaled: (segment
    # kind, row or segment, column or segment, fraction along, side of the site).
    slots = (on_vertical(sr[2], hc[3], 0.5, -1), on_horizontal(hr[1], sc[0], 0.5, -1),
             on_vertical(sr[1], hc[0], 1 / 3, -1), on_vertical(sr[1], hc[0], 2 / 3, +1),
             on_horizontal(hr[0], sc[2], 0.5, -1))
    if random_targets:
        rng = np.random.default_rng([seed, _TARGET_STREAM])
        picked = rng.permutation(len(segments))[:len(slots)].tolist()
        if len(picked) < len(slots):
            raise ValueError(f"grid world: {len(segments)} hallway segments; random targets "
                             f"need at least {len(slots)}")
        drawn = []
        for i in picked:
            (r, c), (r2, c2) = segments[i]
            t = round(float(rng.uniform(TARGET_FRACTION, 1 - TARGET_FRACTION)), 3)
            side = 1 if rng.random() < 0.5 else -1
            drawn.append(on_horizontal(r, c, t, side) if r == r2 else on_vertical(r, c, t, side))
        slots = tuple(drawn)
    if len(office["targets"]) != len(slots):
        raise ValueError(f"grid world: the office manifest has {len(office['targets'])} "
                         f"targets; the generator places {len(slots)}")
    targets = dict(zip(office["targets"], slots))
    used = {seg for seg, *_ in targets.values()}
    obstacles = []
    offset = half - _OBSTACLE
    for seg, pos in (
            (((hr[2], sc[1]), (hr[2], sc[1] + 1)), (0.0, +offset)),     # office obstacle_0
            (((sr[0], hc[2]), (sr[0] + 1, hc[2])), (-offset, 0.0)),     # obstacle_1
            (((hr[3], sc[1]), (hr[3], sc[1] + 1)), (0.0, -offset))):    # obstacle_2
        if seg in used:
            continue
        used.add(seg)
        (xa, ya), (xb, yb) = xy(*seg[0]), xy(*seg[1])
        obstacles.append(((xa + xb) / 2 + pos[0], (ya + yb) / 2 + pos[1]))

    closed = set()
    if closed_fraction > 0:
        want = int(round(closed_fraction * len(segments)))
        order = np.random.default_rng(seed).permutation(len(segments)).tolist()
        open_ = set(segments)
        for i in order:
            if len(closed) >= want:
                break
            seg = segments[i]
            if seg in used:
                continue
            rest = open_ - {seg}
            if _connected(len(index), [(index[a], index[b]) for a, b in rest]):
                open_ = rest
                closed.add(seg)

    # ------------------------------------------------------------------ the MJCF
    cx, cy = right / 2, top / 2
    extent_x, extent_y = right / 2 + half + 2 * _WALL + 0.3, top / 2 + half + 2 * _WALL + 0.3
    geoms = [f"    <!-- office blocks: block_{{r}}{{c}} between intersections (r, c) and "
             f"(r + 1, c + 1), {2 * block_half:g} m square -->"]
    for r in range(n_rows - 1):
        for c in range(n_cols - 1):
            x, y = pitch * c + pitch / 2, top - pitch * r - pitch / 2
            geoms.append(f'    <geom name="block_{tag(r, c)}" class="block" '
                         f'pos="{_num(x)} {_num(y)} 0.5" size="{_num(block_half)} '
                         f'{_num(block_half)} 0.5"/>')
    if closed:
        geoms.append("    <!-- closed hallways: a block across each -->")
        for seg in segments:
            if seg in closed:
                (xa, ya), (xb, yb) = xy(*seg[0]), xy(*seg[1])
                hx, hy = (block_half, half) if ya == yb else (half, block_half)
                geoms.append(f'    <geom name="block_closed_{tag(*seg[0])}_{tag(*seg[1])}" '
                             f'class="block" pos="{_num((xa + xb) / 2)} {_num((ya + yb) / 2)} '
                             f'0.5" size="{_num(hx)} {_num(hy)} 0.5"/>')
    lx, ly = right / 2 + half + 2 * _WALL, top / 2 + half + 2 * _WALL
    geoms.append(f"    <!-- outer walls, {2 * _WALL:g} thick, inner faces at x = {_num(-half)} "
                 f"and {_num(right + half)}, y = {_num(-half)} and {_num(top + half)} -->")
    for wall, (x, y, sx, sy) in (("north", (cx, top + half + _WALL, lx, _WALL)),
                                 ("south", (cx, -half - _WALL, lx, _WALL)),
                                 ("east", (right + half + _WALL, cy, _WALL, ly)),
                                 ("west", (-half - _WALL, cy, _WALL, ly))):
        geoms.append(f'    <geom name="wall_{wall}" class="wall" pos="{_num(x)} {_num(y)} 0.5" '
                     f'size="{_num(sx)} {_num(sy)} 0.5"/>')
    geoms.append("    <!-- hallway obstacles, flush against one side -->")
    for k, (x, y) in enumerate(obstacles):
        geoms.append(f'    <geom name="obstacle_{k}" class="obstacle" pos="{_num(x)} '
                     f'{_num(y)} 0.3"/>')
    geoms.append("    <!-- errand targets: white squares on the face of a block or wall, half "
                 "a hallway from the approach point -->")
    for t, (_, (x, y), (sx, sy), _) in targets.items():
        geoms.append(f'    <site name="target_{t}" class="target" pos="{_num(x)} {_num(y)} '
                     f'0.25" size="{_num(sx)} {_num(sy)} 0.25"/>')
    view = max(right, top) + w + 1.0
    # The top camera: orthographic (fovy = the visible height, m) while MuJoCo takes the
    # height (under 180); beyond, a perspective view from high enough to see every wall.
    if top + w + 1.0 < 180:
        camera = (f'projection="orthographic" fovy="{_num(top + w + 1.0)}"',
                  max(30.0, view))
    else:
        camera = ('fovy="60"', 1.0 + 0.55 * view / np.tan(np.radians(30.0)) * 1.0)
    xml = _MJCF.format(
        name=name, rows=n_rows, cols=n_cols, pitch=_num(pitch), w=_num(w), seed=seed,
        closed=len(closed), cx=_num(cx), cy=_num(cy), extent=_num(max(cx, cy) + 2),
        zfar=_num(max(200.0, 4 * view)), cam_z=_num(round(camera[1], 1)), camera=camera[0],
        fx=_num(extent_x), fy=_num(extent_y),
        repeat=_num(max(1.0, round(max(extent_x, extent_y) * 2 / 1.05))),
        geoms="\n".join(geoms))
    (out_dir / f"{name}.xml").write_text(xml)

    # ------------------------------------------------------------------ the manifest
    start = f"I{tag(0, 0)}"
    lines = [f"# A generated grid office ({n_rows} x {n_cols} intersections, pitch {pitch:g} m, "
             f"hallways {w:g} m, {len(closed)} closed, seed {seed}"
             f"{', targets at random' if random_targets else ''}):",
             "# hdca_mj.suite.generate.grid_world. The format: assets/README.md.", "",
             "[world]", f'name = "{name}"', f'mjcf = "{name}.xml"',
             f'description = "A generated {n_rows}x{n_cols} grid of {w:g} m hallways'
             f' ({len(closed)} closed) around office blocks; the office\'s 5 targets'
             f'{" at random (seed " + str(seed) + ")" if random_targets else ""}."',
             f"interior = [[{-half!r}, {-half!r}], [{right + half!r}, {top + half!r}]]",
             f"hallway_width = {w!r}", f"block_length = {2 * block_half!r}", f"pitch = {pitch!r}",
             f'default_start = "{start}"',
             f'showcase_start = "I{tag(hr[1], hc[2])}"', "",
             f"# I{tag(0, 0)}..I{tag(n_rows - 1, n_cols - 1)}: row r (0 north), column c "
             f"(0 west), at x = {pitch:g} c, y = {top:g} - {pitch:g} r.", "[intersections]"]
    for r in range(n_rows):
        for c in range(n_cols):
            x, y = xy(r, c)
            lines.append(f"I{tag(r, c)} = [{float(x)!r}, {float(y)!r}]")
    lines += ["", "[hallways]", "segments = ["]
    lines += [f'    ["I{tag(*a)}", "I{tag(*b)}"],' for a, b in segments if (a, b) not in closed]
    lines += ["]", ""]
    for t, (_, _, _, (ax, ay)) in targets.items():
        spec = office["targets"][t]
        lines += [f"[targets.{t}]", f"approach = [{float(ax)!r}, {float(ay)!r}]",
                  f'errand = "{spec["errand"]}"', f'label = "{spec.get("label", t)}"',
                  f'map_label = "{spec.get("map_label", t)}"', ""]
    lines += ["[carrying]"] + [f"{k} = {v!r}" for k, v in office["carrying"].items()] + [""]
    for e, spec in office["errands"].items():
        lines += [f"[errands.{e}]"] + [f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v!r}"
                                       for k, v in spec.items()] + [""]
    manifest = out_dir / f"{name}.world.toml"
    manifest.write_text("\n".join(lines))
    return manifest


_MJCF = """\
<!-- A generated grid office: {rows} x {cols} intersections {pitch} m apart, {w} m hallways,
     {closed} closed (seed {seed}), office blocks between them, the office's five targets and
     three obstacles at scaled positions. Written by hdca_mj.suite.generate.grid_world; what
     the geometry means is in the manifest {name}.world.toml. SI units (m, rad, s). -->
<mujoco model="{name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <statistic center="{cx} {cy} 0" extent="{extent}"/>

  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="1280" offheight="960" azimuth="90" elevation="-55"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.05 0.05 0.05"/>
    <map znear="0.01" zfar="{zfar}"/>
  </visual>

  <default>
    <default class="office">
      <geom type="box" contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001"/>
      <default class="block">
        <geom size="2.0 2.0 0.5" material="block"/>
      </default>
      <default class="wall">
        <geom material="wall"/>
      </default>
      <default class="obstacle">
        <geom size="0.2 0.2 0.3" material="obstacle"/>
      </default>
      <default class="target">
        <site type="box" material="target" group="0"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.62 0.60 0.56" rgb2="0.58 0.56 0.52" width="300" height="300"/>
    <material name="floor" texture="floor" texrepeat="{repeat} {repeat}" reflectance="0"/>
    <material name="block" rgba="0.72 0.62 0.46 1" specular="0"/>
    <material name="wall" rgba="0.35 0.38 0.45 1"/>
    <material name="obstacle" rgba="0.02 0.02 0.02 1"/>
    <material name="target" rgba="1 1 1 1" emission="1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="{cx} {cy} {cam_z}" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
    <camera name="top" mode="fixed" pos="{cx} {cy} {cam_z}" xyaxes="1 0 0 0 1 0" {camera}/>
    <geom name="floor" type="plane" pos="{cx} {cy} 0" size="{fx} {fy} 1" material="floor" contype="1" conaffinity="1" condim="3"/>

{geoms}
  </worldbody>

</mujoco>
"""
