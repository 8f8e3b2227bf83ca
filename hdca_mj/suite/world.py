"""Worlds as data: a world's MJCF (the geometry) and its manifest (what the geometry means).

A world is two files side by side (the format is documented in assets/README.md):

  * NAME.xml, MJCF: blocks, walls and obstacles (geoms named block_*, wall_*, obstacle_*,
    all boxes), one site `target_T` per target, cameras, lights, options. No couriers.
  * NAME.world.toml, the manifest: the intersections (name -> x, y), the hallway segments
    between them (the path planner's graph; any layout, hallways may be missing), the
    targets in observation order with their approach points and errands, what a courier
    carries at the start, and per errand what a service does to what it carries.

`load_world(path)` reads and validates the manifest (pydantic; a bad value is a one-line
`WorldError` naming the file, the field and the valid choices); `build_mjcf(world, n)` is the
MJCF with n couriers made from the courier template (assets/courier.xml): bodies, contact
excludes, actuators, wheel sensors and one proximity sensor per target. The manifest travels
inside the compiled model (a `<custom><text>` element), so the suite's `Physics` knows its
world whatever way it was built or copied.

This is the only module that knows the default world's file names; the suite, the agent and
the experiments take everything from a `World` or from `Physics.world_map()`.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field, model_validator

from hdca_mj.util.resources import data_dir
from hdca_mj.util.schema import FiniteFloat, Strict, parse

DEFAULT_WORLD = "office"
MAX_ROBOTS = 3
TEXT_NAME = "hdca_world"       # the <custom><text> element that carries the manifest
_STATIC_PREFIXES = ("block_", "wall_", "obstacle_")
_PIP_SPACING = 0.16            # m, between the identity pips on a courier's mast
_COURIER_SPACING = 0.5         # m, couriers' model positions (moved at every episode start)

Point = Annotated[list[FiniteFloat],
                  Field(min_length=2, max_length=2)]


class WorldError(ValueError):
    """A world file that cannot be used; the message names the file and the field."""


# ------------------------------------------------------------------------------ the schema
class _WorldTable(Strict, strict=False):
    name: str
    mjcf: str
    description: str = ""
    interior: Annotated[list[Point], Field(min_length=2, max_length=2)]
    hallway_width: FiniteFloat = Field(gt=0)
    block_length: FiniteFloat | None = Field(None, gt=0)
    pitch: FiniteFloat | None = Field(None, gt=0)
    default_start: str
    showcase_start: str | None = None


class _Hallways(Strict):
    segments: list[Annotated[list[str], Field(min_length=2, max_length=2)]] = Field(
        min_length=1)


class _Target(Strict, strict=False):
    approach: Point
    errand: str
    label: str = ""
    map_label: str = ""
    label_at: Point | None = None


class _Errand(Strict, strict=False):
    item: str
    set: FiniteFloat | None = None
    add: FiniteFloat | None = None

    @model_validator(mode="after")
    def _one_effect(self):
        if (self.set is None) == (self.add is None):
            raise ValueError("exactly one of set, add is needed")
        return self


class _Manifest(Strict, strict=False):
    world: _WorldTable
    intersections: dict[str, Point] = Field(min_length=1)
    hallways: _Hallways
    targets: dict[str, _Target] = Field(min_length=1)
    carrying: dict[str, FiniteFloat] = Field(min_length=1)
    errands: dict[str, _Errand] = Field(min_length=1)


# ------------------------------------------------------------------------------ the world
@dataclasses.dataclass(frozen=True)
class World:
    """A validated world: the manifest's content, in observation order.

    Attributes:
      name, description; manifest, mjcf: the two files (absolute paths).
      intersections: name -> (x, y), file order.
      hallways: segments as index pairs (a < b) into `intersections`, sorted.
      targets: target names, observation order; approach: (x, y) per target; target_errand:
        the errand index of each target; labels, map_labels, label_at: per target.
      errands: errand names (observation `errands_done` order); errand_item: the item index
        each errand acts on; errand_effect: ("set" or "add", amount) per errand.
      items: carried item names (observation `carrying` order); initial_carrying: counts.
      interior: ((x lo, y lo), (x hi, y hi)), the free floor's bounds.
      hallway_width, block_length, pitch: m (block_length, pitch None where not uniform).
      default_start, showcase_start: intersection names.
    """

    name: str
    description: str
    manifest: Path
    mjcf: Path
    intersections: dict
    hallways: tuple
    targets: tuple
    approach: tuple
    target_errand: tuple
    labels: tuple
    map_labels: tuple
    label_at: tuple
    errands: tuple
    errand_item: tuple
    errand_effect: tuple
    items: tuple
    initial_carrying: tuple
    interior: tuple
    hallway_width: float
    block_length: float | None
    pitch: float | None
    default_start: str
    showcase_start: str

    def start_names(self) -> str:
        """The intersections for a message: 'I00..I33', or every name if few."""
        names = list(self.intersections)
        return ", ".join(names) if len(names) <= 4 else f"{names[0]}..{names[-1]}"

    def midpoints(self) -> tuple:
        """The midpoint of every hallway segment, in segment order."""
        xy = list(self.intersections.values())
        return tuple(((xy[a][0] + xy[b][0]) / 2, (xy[a][1] + xy[b][1]) / 2)
                     for a, b in self.hallways)

    def to_json(self) -> str:
        d = dataclasses.asdict(self)
        d["manifest"], d["mjcf"] = str(self.manifest), str(self.mjcf)
        return json.dumps(d, separators=(",", ":"))

    def files(self) -> tuple[Path, Path, Path]:
        """Every file the world is made of: manifest, MJCF, courier template."""
        return (self.manifest, self.mjcf, courier_template())

    def digest(self) -> str:
        """16 hex digits of SHA-256 over the world's files (fingerprints, provenance)."""
        h = hashlib.sha256()
        for f in self.files():
            h.update(f.read_bytes())
        return h.hexdigest()[:16]


def courier_template() -> Path:
    return data_dir("assets") / "courier.xml"


def default_world_path() -> Path:
    return data_dir("assets") / f"{DEFAULT_WORLD}.world.toml"


def available_worlds() -> list[str]:
    return sorted(p.name[:-len(".world.toml")] for p in data_dir("assets").glob("*.world.toml"))


def manifest_path(world: str | Path | None) -> Path:
    """The manifest of `world`: a shipped world's name (office, clinic), a manifest
    (NAME.world.toml), or an MJCF file (NAME.xml, its manifest NAME.world.toml beside it)."""
    if world is None:
        return default_world_path()
    p = Path(world)
    if p.suffix == ".xml":
        p = p.with_name(p.stem + ".world.toml")
    elif p.suffix != ".toml" and not p.is_file():
        p = data_dir("assets") / f"{world}.world.toml"
    if not p.is_file():
        raise WorldError(f"world {str(world)!r}: valid choices are "
                         f"{', '.join(available_worlds())}, a NAME.world.toml manifest or "
                         "a NAME.xml with its manifest beside it")
    return p.resolve()


def load_world(world: "str | Path | World | None" = None) -> World:
    """The validated world (default: the paper's office). Cached per file content."""
    if isinstance(world, World):
        return world
    path = manifest_path(world)
    data = path.read_bytes()
    return _load(str(path), hashlib.sha256(data).hexdigest())


@functools.lru_cache(maxsize=16)
def _load(path_text: str, _content_hash: str) -> World:
    path = Path(path_text)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise WorldError(f"{path}: not valid TOML ({e})") from None
    m = parse(_Manifest, raw, str(path), WorldError)

    def fail(field, problem):
        return WorldError(f"{path}: {field}: {problem}")

    w = m.world
    mjcf = (path.parent / w.mjcf).resolve()
    if not mjcf.is_file():
        raise fail("world.mjcf", f"{w.mjcf!r}: no such file beside the manifest")
    names = list(m.intersections)
    inter = {k: (float(v[0]), float(v[1])) for k, v in m.intersections.items()}
    for field, start in (("world.default_start", w.default_start),
                         ("world.showcase_start", w.showcase_start)):
        if start is not None and start not in inter:
            raise fail(field, f"{start!r}: valid choices are {', '.join(names)}")
    lo, hi = w.interior
    if not (lo[0] < hi[0] and lo[1] < hi[1]):
        raise fail("world.interior", f"{w.interior!r}: [[x lo, y lo], [x hi, y hi]] with lo < hi")
    for k, (x, y) in inter.items():
        if not (lo[0] < x < hi[0] and lo[1] < y < hi[1]):
            raise fail(f"intersections.{k}", f"{[x, y]!r}: outside world.interior")
    segments = set()
    position = {name: i for i, name in enumerate(names)}
    for i, (a, b) in enumerate(m.hallways.segments):
        for end in (a, b):
            if end not in inter:
                raise fail(f"hallways.segments[{i}]", f"unknown intersection {end!r}; valid "
                           f"choices are {', '.join(names)}")
        if a == b:
            raise fail(f"hallways.segments[{i}]", f"{[a, b]!r}: two different intersections")
        pair = tuple(sorted((position[a], position[b])))
        if pair in segments:
            raise fail(f"hallways.segments[{i}]", f"{[a, b]!r}: each segment once")
        segments.add(pair)
    # Every intersection reachable from every other (one connected graph).
    neighbours = {}
    for a, b in segments:
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    reach, todo = {0}, [0]
    while todo:
        for v in neighbours.get(todo.pop(), ()):
            if v not in reach:
                reach.add(v)
                todo.append(v)
    if len(reach) != len(names):
        cut = [names[i] for i in range(len(names)) if i not in reach]
        raise fail("hallways.segments", f"intersections {', '.join(cut)} are not connected "
                   f"to {names[0]}")
    items = tuple(m.carrying)
    errands = tuple(m.errands)
    for name, e in m.errands.items():
        if e.item not in items:
            raise fail(f"errands.{name}.item", f"{e.item!r}: valid choices are "
                       f"{', '.join(items)} (the [carrying] items)")
    for name, t in m.targets.items():
        if t.errand not in errands:
            raise fail(f"targets.{name}.errand", f"{t.errand!r}: valid choices are "
                       f"{', '.join(errands)}")
    served = {t.errand for t in m.targets.values()}
    for name in errands:
        if name not in served:
            raise fail(f"errands.{name}", "no target serves it (a target's errand is needed)")
    targets = tuple(m.targets)
    return World(
        name=w.name, description=w.description, manifest=path, mjcf=mjcf,
        intersections=inter, hallways=tuple(sorted(segments)), targets=targets,
        approach=tuple((float(t.approach[0]), float(t.approach[1]))
                       for t in m.targets.values()),
        target_errand=tuple(errands.index(t.errand) for t in m.targets.values()),
        labels=tuple(t.label or n for n, t in m.targets.items()),
        map_labels=tuple(t.map_label or t.label or n for n, t in m.targets.items()),
        label_at=tuple(tuple(t.label_at) if t.label_at else None for t in m.targets.values()),
        errands=errands, errand_item=tuple(items.index(e.item) for e in m.errands.values()),
        errand_effect=tuple(("set", e.set) if e.set is not None else ("add", e.add)
                            for e in m.errands.values()),
        items=items, initial_carrying=tuple(float(v) for v in m.carrying.values()),
        interior=((float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))),
        hallway_width=float(w.hallway_width),
        block_length=None if w.block_length is None else float(w.block_length),
        pitch=None if w.pitch is None else float(w.pitch),
        default_start=w.default_start, showcase_start=w.showcase_start or w.default_start)


def world_from_json(text: str) -> World:
    d = json.loads(text)
    d["manifest"], d["mjcf"] = Path(d["manifest"]), Path(d["mjcf"])
    d["intersections"] = {k: tuple(v) for k, v in d["intersections"].items()}
    for k in ("hallways", "approach", "errand_effect", "label_at", "interior"):
        d[k] = tuple(tuple(x) if isinstance(x, list) else x for x in d[k])
    for k in ("targets", "target_errand", "labels", "map_labels", "errands", "errand_item",
              "items", "initial_carrying"):
        d[k] = tuple(d[k])
    return World(**d)


# ------------------------------------------------------------------------------ the MJCF
def build_mjcf(world: World, n_robots: int) -> str:
    """The world's MJCF with couriers 0..n_robots-1 (from the courier template) and the
    manifest as a custom text element."""
    key = (world.to_json(), n_robots, world.digest())
    xml = _MJCF_CACHE.get(key)
    if xml is None:
        xml = _MJCF_CACHE[key] = _build_mjcf(world, n_robots)
    return xml


_MJCF_CACHE: dict = {}


def _build_mjcf(world: World, n_robots: int) -> str:
    try:
        root = ET.fromstring(world.mjcf.read_text())
    except ET.ParseError as e:
        raise WorldError(f"{world.mjcf}: not valid XML ({e})") from None
    template = ET.fromstring(courier_template().read_text())

    def section(tag):
        found = root.find(tag)
        if found is None:
            found = ET.SubElement(root, tag)
        return found

    worldbody = root.find("worldbody")
    if worldbody is None:
        raise WorldError(f"{world.mjcf}: no <worldbody>")
    sites = {s.get("name") for s in root.iter("site")}
    for i, t in enumerate(world.targets):
        if f"target_{t}" not in sites:
            raise WorldError(f"{world.manifest}: targets.{t}: the MJCF {world.mjcf.name} has "
                             f"no site 'target_{t}'")
    for body in root.iter("body"):
        if body.get("name", "").startswith("courier"):
            raise WorldError(f"{world.mjcf}: body {body.get('name')!r}: a world has no "
                             "couriers (they are added from assets/courier.xml)")
    for child in template.find("default"):
        section("default").append(child)
    unused = {f"courier{k}" for k in range(n_robots, MAX_ROBOTS)}
    for child in template.find("asset"):
        if child.get("name") not in unused:
            section("asset").append(child)
    body_text = ET.tostring(template.find("worldbody/body"), encoding="unicode")
    x0, y0 = world.intersections[world.default_start]
    contact, actuator, sensor = section("contact"), section("actuator"), section("sensor")
    for k in range(n_robots):
        prefix = f"courier{k}"
        body = ET.fromstring(body_text.replace("COURIER", prefix))
        body.set("pos", f"{x0!r} {y0 - _COURIER_SPACING * k!r} {body.get('pos').split()[2]}")
        mast = next(i for i, g in enumerate(body) if g.get("name") == f"{prefix}_mast")
        for j in range(k + 1):
            y = (j - k / 2) * _PIP_SPACING
            body.insert(mast + 1 + j, ET.Element("geom", {
                "name": f"{prefix}_pip{j + 1}", "class": "marker", "type": "cylinder",
                "pos": f"-0.05 {y:.2f} 0.54", "size": "0.07 0.01", "material": "pip"}))
        worldbody.append(body)
        for tag, dest in (("contact", contact), ("actuator", actuator), ("sensor", sensor)):
            for child in template.find(tag):
                dest.append(ET.fromstring(
                    ET.tostring(child, encoding="unicode").replace("COURIER", prefix)))
        for t in world.targets:
            ET.SubElement(sensor, "framepos", {
                "name": f"{prefix}_to_{t}", "objtype": "site", "objname": f"target_{t}",
                "reftype": "site", "refname": f"{prefix}_center"})
    custom = section("custom")
    ET.SubElement(custom, "text", {"name": TEXT_NAME, "data": world.to_json()})
    return ET.tostring(root, encoding="unicode")


def is_static(name: str) -> bool:
    return name.startswith(_STATIC_PREFIXES)


def compile_error(world: World, error: Exception) -> WorldError:
    """MuJoCo's error compiling the world's MJCF (with its couriers) as one line naming the
    world's MJCF file and the line MuJoCo reports in it: the file alone is compiled again so
    that the line is the file's own (the couriers' template adds lines of its own); if the
    file alone compiles, the clash is with what the couriers add, said so."""
    import re

    import mujoco

    def one_line(e: Exception) -> tuple[str, str | None]:
        text = re.sub(r"^(XML Error: )?(Error: )?", "", str(e).strip())
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        line = None
        for ln in lines[1:]:
            found = re.search(r"line (\d+)", ln)
            if found:
                line = found.group(1)
        element = next((re.search(r"Element '([^']+)'", ln) for ln in lines[1:]
                        if "Element '" in ln), None)
        what = lines[0] if lines else "MuJoCo could not compile it"
        if element is not None and f" {element.group(1)}" not in what:
            what += f" (element <{element.group(1)}>)"
        return what, line

    try:
        mujoco.MjModel.from_xml_path(str(world.mjcf))
    except ValueError as alone:
        what, line = one_line(alone)
        return WorldError(f"{world.mjcf}: {f'line {line}: ' if line else ''}{what} "
                          "(MuJoCo's MJCF compiler)")
    except Exception:  # noqa: BLE001 - the file alone cannot be compiled for another reason
        pass
    what, _ = one_line(error)
    return WorldError(f"{world.mjcf}: {what}, with the couriers added from "
                      f"{courier_template().name} (MuJoCo's MJCF compiler; a name of the "
                      "world may clash with a courier's: courier0..., its geoms and sites)")
