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
  requests         {target = "T", at = [30.0]} or a seeded Poisson process: errands that
                   arrive during the run (`hdca_mj.suite.requests` documents them).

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
import xml.etree.ElementTree as ET
from typing import Annotated, Any, ClassVar, Literal, Mapping, Sequence, Union

from pydantic import Field, ValidationError, field_validator

from hdca_mj.suite import requests as _requests
from hdca_mj.util.geometry import segment_clear
from hdca_mj.util.documented import DocumentedParameter, documented  # noqa: F401
from hdca_mj.util.resources import data_dir
from hdca_mj.util.schema import (FiniteFloat, Strict, WholeNumber, describe, field_path,
                                 problem, rule)

EVENT_TYPES = ("hallway_blocked", "target_closed", "target_stock", "requests")
REFUSAL_REASONS = ("closed", "empty")          # codes 1, 2 of the `refused` observation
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


def documented_parameters() -> list[DocumentedParameter]:
    """assets/events.toml's entries in file order, with unit and why (the documentation's
    parameters page lists them as `hdca params` lists the domain's)."""
    import tomllib
    raw = tomllib.loads((data_dir("assets") / "events.toml").read_text())
    return documented(raw)


# ------------------------------------------------------------------------------ the schema
def _time(low: str, test) -> Any:
    return rule(test, lambda v: f"{v!r}: valid range is a time {low} s")


class _HallwayBlockedEvent(Strict):
    what: ClassVar[str] = "a hallway_blocked event"
    type: Literal["hallway_blocked"]
    hallway: Annotated[list[str], Field(min_length=2, max_length=2)]
    start: Annotated[FiniteFloat, _time(">= 0", lambda v: v >= 0)] = Field(0.0, alias="from")
    end: FiniteFloat | None = Field(None, alias="until")      # None: the whole episode

    @field_validator("end", mode="before")
    @classmethod
    def _whole_episode(cls, v):
        return None if isinstance(v, float) and v == math.inf else v

    @field_validator("end")
    @classmethod
    def _after_start(cls, v, info):
        start = info.data.get("start")
        if v is not None and start is not None and v <= start:
            raise problem(f"{v!r}: valid range is a time > from ({start:g} s), or none (the "
                          "whole episode)")
        return v


class _TargetClosedEvent(Strict):
    what: ClassVar[str] = "a target_closed event"
    type: Literal["target_closed"]
    target: str
    until: Annotated[FiniteFloat, _time("> 0", lambda v: v > 0)]


class _TargetStockEvent(Strict):
    what: ClassVar[str] = "a target_stock event"
    type: Literal["target_stock"]
    target: str
    items: Annotated[WholeNumber, rule(lambda v: v >= 0,
                                       lambda v: f"{v!r}: valid range is a whole number >= 0")]


_Event = Annotated[Union[_HallwayBlockedEvent, _TargetClosedEvent, _TargetStockEvent,
                         _requests.RequestsEvent],
                   Field(discriminator="type")]


class _Events(Strict):
    events: list[_Event]


# ------------------------------------------------------------------- the meaning checks
def _hallway(e: _HallwayBlockedEvent, field: str, intersections, pitch, hallways,
             hallway_width: float) -> HallwayBlocked:
    """The block of `e` on the world: two neighbouring intersections of it."""
    hall = e.hallway
    if not all(h in intersections for h in hall):
        raise ValueError(f"{field}.hallway: {hall!r}: two neighbouring intersections "
                         f"(valid names: {', '.join(intersections)})")
    (xa, ya), (xb, yb) = intersections[hall[0]], intersections[hall[1]]
    dx, dy = abs(xa - xb), abs(ya - yb)
    if hallways is not None:
        if frozenset(hall) not in hallways:
            raise ValueError(f"{field}.hallway: {list(hall)!r}: not neighbours (not a hallway "
                             "segment of the world: its manifest's [hallways])")
    elif not (math.isclose(max(dx, dy), pitch) and math.isclose(min(dx, dy), 0.0,
                                                                abs_tol=1e-9)):
        raise ValueError(f"{field}.hallway: {list(hall)!r}: not neighbours (a hallway block "
                         f"joins two intersections {pitch:g} m apart in x or y)")
    depth, width = parameters()["blocker"]["depth"] / 2, hallway_width / 2
    half = (depth, width) if dx > dy else (width, depth)
    end = math.inf if e.end is None else e.end
    return HallwayBlocked((hall[0], hall[1]), e.start, end, ((xa + xb) / 2, (ya + yb) / 2),
                          half)


def _target(e, field: str, targets: Sequence[str]):
    if e.target not in targets:
        raise ValueError(f"{field}.target: {e.target!r}: valid choices are {', '.join(targets)}")
    if isinstance(e, _TargetClosedEvent):
        return TargetClosed(e.target, e.until)
    return TargetStock(e.target, e.items)


def _one_per_target(out: Sequence, source: str) -> None:
    seen: dict = {}
    for i, e in enumerate(out):
        key = (type(e).__name__, getattr(e, "target", None))
        if not isinstance(e, (HallwayBlocked, _requests.Requests)) and key in seen:
            raise ValueError(f"{source}[{i}]: a second {e.to_dict()['type']} event at "
                             f"{e.target} (also {source}[{seen[key]}]): one per target")
        seen[key] = i


def parse(events: Sequence[Any] | None, intersections: Mapping[str, Sequence[float]],
          pitch: float | None, hallway_width: float, targets: Sequence[str],
          source: str = "events", hallways=None) -> tuple:
    """The validated events (a tuple of HallwayBlocked, TargetClosed, TargetStock), from a
    list of tables (or of events already parsed): the schema, then the checks against the
    world. A bad entry is a one-line ValueError naming `source`, the field and the valid
    choices. `hallways`: the world's hallway segments (sets of two intersection names);
    without them, neighbours are `pitch` apart in x or y."""
    if events is None:
        return ()
    if isinstance(events, (str, bytes, Mapping)) or not isinstance(events, Sequence):
        raise ValueError(f"{source}: {events!r}: a list of event tables "
                         f"(type {', '.join(EVENT_TYPES)})")
    tables = [e.to_dict() if isinstance(e, (HallwayBlocked, TargetClosed, TargetStock,
                                            _requests.Requests)) else e
              for e in events]
    for i, e in enumerate(tables):
        if not isinstance(e, Mapping):
            raise ValueError(f"{source}[{i}]: {e!r}: a table with a type "
                             f"({', '.join(EVENT_TYPES)})")
    try:
        schema = _Events.model_validate({"events": [dict(e) for e in tables]})
    except ValidationError as err:
        parts, text = describe(err, _Events)
        raise ValueError(f"{source}{field_path(parts[1:])}: {text}") from None
    out = []
    for i, e in enumerate(schema.events):
        field = f"{source}[{i}]"
        if isinstance(e, _HallwayBlockedEvent):
            out.append(_hallway(e, field, intersections, pitch, hallways, hallway_width))
        elif isinstance(e, _requests.RequestsEvent):       # requests over time
            out.append(_requests.build(e, field, targets, tables[i]))
        else:
            out.append(_target(e, field, targets))
    _one_per_target(out, source)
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
