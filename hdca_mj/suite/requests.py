"""Requests over time: errands that arrive during a run at targets of the world (the task's
side; it knows nothing of BDI).

Declared as world events (an experiment file's `[[events]]`, or the task kwarg
`events=[...]`), each a table of type `requests`:

  requests  {target = "T", at = [30.0, 90.0]}
            Requests at target T at the given times (s).
            {targets = ["T1", "T2"], rate = 0.0333, count = 20, from = 0.0, until = 600.0,
             seed = 0}
            Arrivals of a Poisson process of `rate` (1/s; or a table {value, unit = "1/s",
            why}) from `from` (s, default 0): exponential gaps drawn from a NumPy Generator
            seeded by `seed` (a whole number, default 0), until `count` arrivals or the
            first arrival at or after `until` (s), whichever comes first (one of them is
            needed).
            {targets = [...], count = 20, until = 600.0, seed = 0}   (no rate)
            The Poisson process conditioned on exactly `count` arrivals in [from, until):
            `count` times drawn uniformly there, sorted ("20 arriving over 10 minutes"; its
            rate is count / (until - from)).
            With several `targets` each arrival's target is drawn uniformly from them by the
            same Generator (with `at` too); `target` names one.

A request is *open* from its arrival until it is served. A courier's service request at a
target with an open request serves the oldest one there (one request per service; the
courier's own errand there, if not yet done, is done by the same service). Each target
still serves each courier's own errand once per episode; requests are served as often as
they arrive. What each courier perceives of the requests (`Errands` adds these observations
only when requests are declared; without them the observation is unchanged):

  request_seen    (n, T)  1.0 where the courier perceives target T's requests now: always
                          with `[perception] range` inf (assets/requests.toml), else while
                          its centre is within that range of T's site
  request_open    (n, T)  the number of open requests at T, where seen (0 elsewhere)
  requests_served (n, T)  how many requests this courier has served at T

Every request's arrival and service time, and who served it, are in `records()` (the run
record's `requests`, with the start time the rollout adds: `hdca_mj.request_records`).
"""
from __future__ import annotations

import collections
import dataclasses
import functools
import math
from typing import Annotated, Any, ClassVar, Literal, Mapping, Sequence

import numpy as np
from pydantic import BeforeValidator, Field, model_validator

from hdca_mj.util.documented import DocumentedParameter, documented
from hdca_mj.util.resources import data_dir
from hdca_mj.util.schema import FiniteFloat, Strict, WholeNumber, is_finite_real, problem, rule


@functools.lru_cache(maxsize=1)
def parameters() -> dict:
    """assets/requests.toml as {section: {name: value}}."""
    import tomllib
    raw = tomllib.loads((data_dir("assets") / "requests.toml").read_text())
    return {s: {k: float(v["value"]) for k, v in table.items()} for s, table in raw.items()}


def documented_parameters() -> list[DocumentedParameter]:
    """assets/requests.toml's entries in file order, with unit and why."""
    import tomllib
    return documented(tomllib.loads((data_dir("assets") / "requests.toml").read_text()))


@dataclasses.dataclass(frozen=True)
class Requests:
    """One `requests` event: its declaration (`to_dict` gives it back) and the arrivals it
    makes, `times` (s, increasing) with `which` (the index into `targets` of each)."""

    targets: tuple[str, ...]
    times: tuple[float, ...]
    which: tuple[int, ...]
    declared: tuple = ()          # the declaration's (key, value) pairs

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.declared}

    def arrivals(self) -> list[tuple[float, str]]:
        return [(t, self.targets[i]) for t, i in zip(self.times, self.which)]


# ------------------------------------------------------------------------------ the schema
def _rate(v: Any) -> Any:
    """A rate as a number (1/s), or a documented table {value, unit = "1/s", why}."""
    if isinstance(v, Mapping):
        if set(v) != {"value", "unit", "why"} or v.get("unit") != "1/s" or not isinstance(
                v.get("why"), str):
            raise problem(f"{dict(v)!r}: a number (1/s) or a table {{value, unit = "
                          "\"1/s\", why}")
        v = v["value"]
    if not is_finite_real(v) or v <= 0:
        raise problem(f"{v!r}: valid range is a rate > 0 (1/s)")
    return float(v)


_Time = Annotated[FiniteFloat, rule(lambda v: v >= 0,
                                    lambda v: f"{v!r}: valid range is a time >= 0 s")]


class RequestsEvent(Strict):
    what: ClassVar[str] = "a requests event"
    type: Literal["requests"]
    target: str | None = None
    targets: Annotated[list[str], Field(min_length=1)] | None = None
    at: Annotated[list[_Time], Field(min_length=1)] | None = None
    rate: Annotated[float, BeforeValidator(_rate)] | None = None
    count: Annotated[WholeNumber, rule(lambda v: v >= 1, lambda v: f"{v!r}: valid range is "
                                       "a whole number >= 1")] | None = None
    start: _Time = Field(0.0, alias="from")
    until: _Time | None = None
    seed: Annotated[WholeNumber, rule(lambda v: v >= 0, lambda v: f"{v!r}: valid range is a "
                                      "whole number >= 0")] = 0

    @model_validator(mode="after")
    def _one_way(self):
        if (self.target is None) == (self.targets is None):
            raise problem("name the request's target (target = \"T\") or its targets "
                          "(targets = [...]), not both")
        if self.at is not None and self.rate is not None:
            raise problem("give the arrival times (at = [...], s) or a Poisson process "
                          "(rate, 1/s; or count and until), not both")
        if self.at is None and self.rate is None and (self.count is None
                                                      or self.until is None):
            raise problem("give the arrival times (at = [...], s), a Poisson rate (rate, "
                          "1/s) with count or until, or count and until (count arrivals "
                          "over [from, until))")
        if self.at is not None and (self.count is not None or self.until is not None
                                    or self.start != 0.0):
            raise problem("count, from and until belong to a Poisson process (rate); with "
                          "at = [...] the times are given")
        if self.rate is not None and self.count is None and self.until is None:
            raise problem("a Poisson process needs count (arrivals) or until (s), or both")
        if self.until is not None and self.until <= self.start:
            raise problem(f"until {self.until:g}: valid range is a time > from "
                          f"({self.start:g} s)")
        return self


def draw(rate: float, start: float, count: int | None, until: float | None,
         rng: np.random.Generator) -> list[float]:
    """Poisson arrival times (s): exponential gaps of mean 1/rate from `start`, at most
    `count` of them, each before `until` (None: no bound on either, but one is given)."""
    times: list[float] = []
    t = start
    while count is None or len(times) < count:
        t += float(rng.exponential(1.0 / rate))
        if until is not None and t >= until:
            break
        times.append(t)
    return times


def build(e: RequestsEvent, field: str, targets: Sequence[str], raw: Mapping) -> Requests:
    """The arrivals of a validated `requests` event on the world's `targets`."""
    names = [e.target] if e.target is not None else list(e.targets)
    key = "target" if e.target is not None else "targets"
    for name in names:
        if name not in targets:
            raise ValueError(f"{field}.{key}: {name!r}: valid choices are {', '.join(targets)}")
    if len(set(names)) != len(names):
        raise ValueError(f"{field}.targets: {names!r}: each target once")
    rng = np.random.default_rng(e.seed)
    if e.at is not None:
        times = sorted(e.at)
    elif e.rate is None:                     # conditioned on `count` arrivals by `until`
        times = sorted(float(t) for t in rng.uniform(e.start, e.until, e.count))
    else:
        times = draw(e.rate, e.start, e.count, e.until, rng)
    which = [int(rng.integers(len(names))) if len(names) > 1 else 0 for _ in times]
    declared = tuple((k, tuple(v) if isinstance(v, list) else v)
                     for k, v in dict(raw).items())
    return Requests(tuple(names), tuple(times), tuple(which), declared)


def requests_of(events: Sequence) -> list[Requests]:
    return [e for e in events if isinstance(e, Requests)]


# ------------------------------------------------------------------------------ the book
class Book:
    """The requests of one episode: which have arrived, which are open at each target, who
    served which and when. The suite's `Errands` owns one (None without requests)."""

    def __init__(self, events: Sequence[Requests], targets: Sequence[str], target_xy,
                 n_couriers: int, perception_range: float | None = None):
        arrivals = sorted((t, targets.index(name)) for e in events for t, name in e.arrivals())
        self.times = [t for t, _ in arrivals]
        self.at = [i for _, i in arrivals]
        self.targets = tuple(targets)
        self.site = [tuple(map(float, xy)) for xy in np.asarray(target_xy)[:, :2].tolist()]
        self.n = n_couriers
        self.range = (parameters()["perception"]["range"] if perception_range is None
                      else float(perception_range))
        self.reset()

    def reset(self) -> None:
        self.arrived = 0
        self.open: list[collections.deque] = [collections.deque() for _ in self.targets]
        self.served_at: list[float | None] = [None] * len(self.times)
        self.served_by: list[int | None] = [None] * len(self.times)
        self.served = [[0.0] * len(self.targets) for _ in range(self.n)]

    def update(self, now: float) -> None:
        """Opens every request that has arrived by `now` (s)."""
        while self.arrived < len(self.times) and self.times[self.arrived] <= now + 1e-9:
            self.open[self.at[self.arrived]].append(self.arrived)
            self.arrived += 1

    def has_open(self, i: int) -> bool:
        return bool(self.open[i])

    def serve(self, k: int, i: int, now: float) -> bool:
        """Courier k's service at target i serves the oldest open request there, if any."""
        if not self.open[i]:
            return False
        j = self.open[i].popleft()
        self.served_at[j], self.served_by[j] = now, k
        self.served[k][i] += 1.0
        return True

    def pending(self) -> bool:
        """Whether a declared request has not yet arrived or not yet been served."""
        return any(s is None for s in self.served_at)

    def perceived(self, k: int, x: float, y: float) -> list[float]:
        """Courier k's [request_seen (T), request_open (T), requests_served (T)] at (x, y)."""
        seen, count = [], []
        for (sx, sy), queue in zip(self.site, self.open):
            on = math.isinf(self.range) or math.hypot(sx - x, sy - y) <= self.range
            seen.append(1.0 if on else 0.0)
            count.append(float(len(queue)) if on else 0.0)
        return seen + count + self.served[k]

    def records(self) -> list[dict]:
        """Per request, in arrival order: target, arrival_s, service_s (None: not served)
        and served_by (the courier's index, None)."""
        return [{"target": self.targets[i], "arrival_s": round(t, 6),
                 "service_s": None if s is None else round(s, 6), "served_by": k}
                for t, i, s, k in zip(self.times, self.at, self.served_at, self.served_by)]
