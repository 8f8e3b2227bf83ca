"""World events of the office: a world that changes under the couriers.

Declared as data (an experiment file's `[[events]]`, or the task kwarg `events=[...]`),
each a table with a `type`:

  hallway_blocked  {hallway = ["A", "B"], from = 0.0, until = 40.0}
                   The hallway segment between intersections A and B (a segment of the
                   world's manifest) is blocked from
                   `from` (s, default 0) until `until` (s, default: the whole episode) by a
                   physical obstacle (a mocap box filling the hallway's width at the block's
                   middle; parked outside the office at other times). A courier that ignores
                   it drives into it: a contact, like any wall's.
  target_closed    {target = "T", until = 45.0}         (T: a target of the world)
                   The target refuses service (reason `closed`) before `until` (s).
  target_stock     {target = "T", items = 0}
                   The target holds `items` items (a whole number >= 0), shared by every
                   courier: once they are given out it refuses service (reason `empty`).

Hallway blocks are named by their two intersections (a segment of the world's `[hallways]`),
targets by the names of `Physics.world_map()`, so that a world file can declare the same
events.

What a courier can perceive of each (`Errands` adds these observations only when events are
declared; without events the observation is unchanged):

  blocked_seen    (n, B)     1.0 where the courier perceives blocker b: it stands in the
                             office and its centre is within `sensing.blocked_range`
                             (assets/events.toml) of the courier's centre, in line of sight
                             (no block, wall or hallway obstacle in between)
  blocked_offset  (n, B, 2)  the perceived blocker's centre in the courier frame (m); 0 where
                             not perceived
  refused         (n, 5)     per target (canonical order), why this step's service request
                             there was refused: 0 not refused (or no request), 1 closed,
                             2 empty (`REFUSAL_REASONS`); a courier learns that a target is
                             closed or empty only by asking for service there

A blocker in the office is seen by `free_distance` and `obstacle_offset` like every static
box, and counted by `wall_contacts` when a courier touches it.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import xml.etree.ElementTree as ET
from typing import Any, Mapping, NamedTuple, Sequence

from hdca_mj.util.geometry import segment_clear
from hdca_mj.util.resources import data_dir

EVENT_TYPES = ("hallway_blocked", "target_closed", "target_stock")
REFUSAL_REASONS = ("closed", "empty")          # codes 1, 2 of the `refused` observation
_KEYS = {"hallway_blocked": ("type", "hallway", "from", "until"),
         "target_closed": ("type", "target", "until"),
         "target_stock": ("type", "target", "items")}
PARK = (-50.0, -50.0)    # m: where a blocker waits outside the office (beyond every wall)


@dataclasses.dataclass(frozen=True)
class HallwayBlocked:
    hallway: tuple[str, str]
    start: float            # s
    end: float              # s (inf: the whole episode)
    center: tuple[float, float]
    half_size: tuple[float, float]

    def active(self, time: float) -> bool:
        return self.start <= time < self.end

    def box(self) -> tuple[float, float, float, float]:
        (cx, cy), (hx, hy) = self.center, self.half_size
        return cx - hx, cy - hy, cx + hx, cy + hy

    def to_dict(self) -> dict:
        out = {"type": "hallway_blocked", "hallway": list(self.hallway), "from": self.start}
        if math.isfinite(self.end):
            out["until"] = self.end
        return out


@dataclasses.dataclass(frozen=True)
class TargetClosed:
    target: str
    until: float            # s

    def to_dict(self) -> dict:
        return {"type": "target_closed", "target": self.target, "until": self.until}


@dataclasses.dataclass(frozen=True)
class TargetStock:
    target: str
    items: int

    def to_dict(self) -> dict:
        return {"type": "target_stock", "target": self.target, "items": self.items}


@functools.lru_cache(maxsize=1)
def parameters() -> dict:
    """assets/events.toml as {section: {name: value}} (each entry's value; unit and why are
    documentation)."""
    import tomllib
    raw = tomllib.loads((data_dir("assets") / "events.toml").read_text())
    return {s: {k: float(v["value"]) for k, v in table.items()} for s, table in raw.items()}


class DocumentedParameter(NamedTuple):
    """One entry of assets/events.toml: `section.key`, its value, unit and the reason."""

    name: str
    value: float
    unit: str
    why: str


def documented_parameters() -> list[DocumentedParameter]:
    """assets/events.toml's entries in file order, with unit and why (the documentation's
    parameters page lists them as `hdca params` lists the domain's)."""
    import tomllib
    raw = tomllib.loads((data_dir("assets") / "events.toml").read_text())
    return [DocumentedParameter(f"{s}.{k}", float(v["value"]), str(v["unit"]), str(v["why"]))
            for s, table in raw.items() for k, v in table.items()]


def _real(value) -> bool:
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and math.isfinite(value))


def parse(events: Sequence[Any] | None, intersections: Mapping[str, Sequence[float]],
          pitch: float | None, hallway_width: float, targets: Sequence[str],
          source: str = "events", hallways=None) -> tuple:
    """The validated events (a tuple of HallwayBlocked, TargetClosed, TargetStock), from a
    list of tables (or of events already parsed). A bad entry is a one-line ValueError naming
    `source`, the field and the valid choices. `hallways`: the world's hallway segments (sets
    of two intersection names); without them, neighbours are `pitch` apart in x or y."""
    if events is None:
        return ()
    if isinstance(events, (str, bytes, Mapping)) or not isinstance(events, Sequence):
        raise ValueError(f"{source}: {events!r}: a list of event tables "
                         f"(type {', '.join(EVENT_TYPES)})")
    out = []
    p = parameters()["blocker"]
    for i, e in enumerate(events):
        field = f"{source}[{i}]"
        if isinstance(e, (HallwayBlocked, TargetClosed, TargetStock)):
            e = e.to_dict()
        if not isinstance(e, Mapping):
            raise ValueError(f"{field}: {e!r}: a table with a type "
                             f"({', '.join(EVENT_TYPES)})")
        kind = e.get("type")
        if kind not in EVENT_TYPES:
            raise ValueError(f"{field}.type: {kind!r}: valid choices are "
                             f"{', '.join(EVENT_TYPES)}")
        unknown = [k for k in e if k not in _KEYS[kind]]
        if unknown:
            raise ValueError(f"{field}.{unknown[0]}: unknown field of a {kind} event; valid "
                             f"choices are {', '.join(_KEYS[kind])}")
        if kind == "hallway_blocked":
            hall = e.get("hallway")
            names = ", ".join(intersections)
            if (not isinstance(hall, (list, tuple)) or len(hall) != 2
                    or not all(isinstance(h, str) and h in intersections for h in hall)):
                raise ValueError(f"{field}.hallway: {hall!r}: two neighbouring intersections "
                                 f"(valid names: {names})")
            (xa, ya), (xb, yb) = intersections[hall[0]], intersections[hall[1]]
            dx, dy = abs(xa - xb), abs(ya - yb)
            if hallways is not None:
                if frozenset(hall) not in hallways:
                    raise ValueError(f"{field}.hallway: {list(hall)!r}: not neighbours (not "
                                     "a hallway segment of the world: its manifest's "
                                     "[hallways])")
            elif not (math.isclose(max(dx, dy), pitch) and math.isclose(min(dx, dy), 0.0,
                                                                        abs_tol=1e-9)):
                raise ValueError(f"{field}.hallway: {list(hall)!r}: not neighbours (a hallway "
                                 f"block joins two intersections {pitch:g} m apart in x or y)")
            start = e.get("from", 0.0)
            end = e.get("until", math.inf)
            if not _real(start) or start < 0:
                raise ValueError(f"{field}.from: {start!r}: valid range is a time >= 0 s")
            if end != math.inf and (not _real(end) or end <= start):
                raise ValueError(f"{field}.until: {end!r}: valid range is a time > from "
                                 f"({start:g} s), or none (the whole episode)")
            depth, width = p["depth"] / 2, hallway_width / 2
            half = (depth, width) if dx > dy else (width, depth)
            out.append(HallwayBlocked((hall[0], hall[1]), float(start), float(end),
                                      ((xa + xb) / 2, (ya + yb) / 2), half))
            continue
        target = e.get("target")
        if target not in targets:
            raise ValueError(f"{field}.target: {target!r}: valid choices are "
                             f"{', '.join(targets)}")
        if kind == "target_closed":
            until = e.get("until")
            if not _real(until) or until <= 0:
                raise ValueError(f"{field}.until: {until!r}: valid range is a time > 0 s")
            out.append(TargetClosed(target, float(until)))
        else:
            items = e.get("items")
            if not isinstance(items, numbers.Integral) or isinstance(items, bool) or items < 0:
                raise ValueError(f"{field}.items: {items!r}: valid range is a whole number "
                                 ">= 0")
            out.append(TargetStock(target, int(items)))
    seen: dict = {}
    for i, e in enumerate(out):
        key = (type(e).__name__, getattr(e, "target", None))
        if not isinstance(e, HallwayBlocked) and key in seen:
            raise ValueError(f"{source}[{i}]: a second {e.to_dict()['type']} event at "
                             f"{e.target} (also {source}[{seen[key]}]): one per target")
        seen[key] = i
    return tuple(out)


def blockers(events: Sequence) -> list[HallwayBlocked]:
    return [e for e in events if isinstance(e, HallwayBlocked)]


def insert_blockers(xml: str, events: Sequence) -> str:
    """The office MJCF with one mocap body per hallway_blocked event (`event_blocker{i}`,
    a box filling its hallway's width, parked outside the office)."""
    bs = blockers(events)
    if not bs:
        return xml
    root = ET.fromstring(xml)
    asset = root.find("asset")
    ET.SubElement(asset, "material", name="event_blocker", rgba="0.85 0.1 0.1 1")
    world = root.find("worldbody")
    height = parameters()["blocker"]["height"]
    for i, b in enumerate(bs):
        body = ET.SubElement(world, "body", name=f"event_blocker{i}", mocap="true",
                             pos=f"{PARK[0] - 2 * i} {PARK[1]} {height / 2}")
        ET.SubElement(body, "geom", name=f"event_blocker{i}", type="box",
                      size=f"{b.half_size[0]} {b.half_size[1]} {height / 2}",
                      contype="1", conaffinity="1", condim="3", material="event_blocker")
    return ET.tostring(root, encoding="unicode")


class World:
    """The events of one episode: which blockers stand, what each target still holds, and
    what a courier perceives of them. The suite's `Errands` owns one (None without events)."""

    def __init__(self, events: Sequence, targets: Sequence[str]):
        self.events = tuple(events)
        self.blockers = blockers(self.events)
        self.targets = tuple(targets)
        self._closed = {targets.index(e.target): e.until for e in self.events
                        if isinstance(e, TargetClosed)}
        self._stock0 = {targets.index(e.target): e.items for e in self.events
                        if isinstance(e, TargetStock)}
        self.range = parameters()["sensing"]["blocked_range"]
        self.reset()

    def reset(self) -> None:
        self.stock = dict(self._stock0)
        self.standing = [False] * len(self.blockers)

    def update_blockers(self, physics, time: float) -> None:
        """Places each blocker in the office while its event is on, parks it otherwise."""
        standing = [b.active(time) for b in self.blockers]
        if standing != self.standing or time == 0.0:
            self.standing = standing
            physics.set_event_blockers([b.box() if s else None
                                        for b, s in zip(self.blockers, standing)])

    def refusal(self, target: int, time: float) -> int:
        """The refusal code (0: served, 1 closed, 2 empty) of a request at `target` at
        `time`; a served request takes one item from a target with a stock."""
        until = self._closed.get(target)
        if until is not None and time < until:
            return 1
        left = self.stock.get(target)
        if left is not None:
            if left <= 0:
                return 2
            self.stock[target] = left - 1
        return 0

    def perceived(self, x: float, y: float, c: float, s: float, static_boxes) -> list[float]:
        """Flat [seen_0, .., seen_B-1, x_0, y_0, ..]: the blockers a courier at (x, y) with
        heading (cos, sin) = (c, s) perceives, and their centres in its frame."""
        seen, offsets = [], []
        for b, on in zip(self.blockers, self.standing):
            dx, dy = b.center[0] - x, b.center[1] - y
            if (on and math.hypot(dx, dy) <= self.range
                    and segment_clear(x, y, b.center[0], b.center[1], static_boxes)):
                seen.append(1.0)
                offsets += (dx * c + dy * s, dy * c - dx * s)
            else:
                seen.append(0.0)
                offsets += (0.0, 0.0)
        return seen + offsets

    def labels(self, time: float, target_xy) -> list[tuple[float, float, str]]:
        """What a picture of the office shows of the events at `time`: (x, y, text) at each
        standing blocker's centre, each closed target, each target out of items
        (`target_xy`: (5, 2) target sites, canonical order)."""
        out = []
        for b, on in zip(self.blockers, self.standing):
            if on:
                until = f" until {b.end:g} s" if math.isfinite(b.end) else ""
                out.append((b.center[0], b.center[1], f"blocked{until}"))
        for i, until in self._closed.items():
            if time < until:
                out.append((float(target_xy[i][0]), float(target_xy[i][1]),
                            f"closed until {until:g} s"))
        for i, left in self.stock.items():
            if left <= 0:
                out.append((float(target_xy[i][0]), float(target_xy[i][1]), "empty"))
        return out
