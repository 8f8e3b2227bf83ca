"""Time limits from the world (`--time-limit auto`; assets/time_limit.toml).

A run's limit is `factor * route / speed + margin`, rounded up to a whole second: route (m)
is the sum of the shortest-path legs over the planner's hallway graph
(`navigation.HallwayGraph.route`) from the start through every task's target, its approach
point, in the domain's list order; speed is the domain's `navigation.speed`; factor and
margin are assets/time_limit.toml's, each with its unit and reason. The commands' default
stays the paper's fixed 150 s (`rollout.DEFAULT_TIME_LIMIT`): `auto` is asked for.
"""
from __future__ import annotations

import functools
import math
from typing import Any, Mapping, NamedTuple

from hdca_mj.util.documented import DocumentedParameter, documented  # noqa: F401
from hdca_mj.util.resources import data_dir

PARAMETERS = {"factor": "1", "margin": "s"}      # name -> unit
AUTO = "auto"


class TimeLimitError(ValueError):
    """assets/time_limit.toml is not valid, or no route exists (one line)."""


def time_limit_file():
    return data_dir("assets") / "time_limit.toml"


@functools.lru_cache(maxsize=1)
def _raw() -> dict:
    import tomllib
    path = time_limit_file()
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise TimeLimitError(f"{path}: not TOML ({e})") from None
    table = raw.get("time_limit")
    if set(raw) != {"time_limit"} or not isinstance(table, dict):
        raise TimeLimitError(f"{path}: valid sections are [time_limit] only")
    for key in table:
        if key not in PARAMETERS:
            raise TimeLimitError(f"{path}: time_limit.{key}: valid choices are "
                                 f"{', '.join(PARAMETERS)}")
    for key, unit in PARAMETERS.items():
        entry = table.get(key)
        v = entry.get("value") if isinstance(entry, dict) else None
        low = 0.0 if key == "margin" else None
        if (not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v)
                or (v < 0 if low is not None else v <= 0)
                or entry.get("unit") != unit or not isinstance(entry.get("why"), str)):
            raise TimeLimitError(f"{path}: time_limit.{key}: a table {{value, unit, why}} with "
                                 f"unit {unit!r} and a finite value "
                                 f"{'>= 0' if low is not None else '> 0'}")
    return raw


def parameters() -> dict[str, float]:
    """{factor, margin} of assets/time_limit.toml."""
    return {k: float(_raw()["time_limit"][k]["value"]) for k in PARAMETERS}


def documented_parameters() -> list[DocumentedParameter]:
    """assets/time_limit.toml's entries in file order, with unit and why."""
    return documented({"time_limit": _raw()["time_limit"]})


def errand_route(domain, world_map: Mapping, start: tuple[float, float]) -> float:
    """The route (m) from `start` through every task's target's approach point in the
    domain's list order, each leg the planner's shortest path (the planner's tables are the
    ones the agents then use: built once per process and map)."""
    from hdca_mj.agent.agent import make_navigator
    graph = make_navigator(domain, world_map).graph
    points = [tuple(start)] + [tuple(world_map["targets"][t]["approach"])
                               for t in domain.targets]
    route = sum(graph.route(a, b)[0] for a, b in zip(points, points[1:]))
    if not math.isfinite(route):
        raise TimeLimitError(f"--time-limit auto: no hallway route from the start {start} "
                             "through every task's target of the world "
                             f"{world_map.get('name', '')!r}; valid choices are a time limit "
                             "in seconds")
    return route


class Limit(NamedTuple):
    seconds: float
    route_m: float
    speed: float

    def text(self) -> str:
        p = parameters()
        return (f"time limit auto: {self.seconds:g} s ({p['factor']:g} x {self.route_m:.0f} m "
                f"/ {self.speed:g} m/s + {p['margin']:g} s)")


def auto_limit(domain, world_map: Mapping, start: tuple[float, float]) -> Limit:
    """The limit of a run from `start` (m) in the world of `world_map` with `domain`."""
    p = parameters()
    speed = float(domain.param("navigation", "speed"))
    route = errand_route(domain, world_map, start)
    return Limit(float(math.ceil(p["factor"] * route / speed + p["margin"])), route, speed)


def resolve(value: Any, domain, world: Any, start: Any) -> tuple[float, str | None]:
    """A command's `--time-limit`: a number of seconds as it is (and no text), or `auto`
    from the world (and the line that says how it was found)."""
    if value != AUTO:
        return float(value), None
    from hdca_mj import rollout
    m = rollout.world_physics(world).world_map()
    limit = auto_limit(domain, m, rollout.start_xy(start, world))
    return limit.seconds, limit.text()
