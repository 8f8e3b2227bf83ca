"""Entries {value, unit, why} of the data files in assets/ (noise, world events, time limits,
several couriers): one row type and one reader for the parameters page."""
from __future__ import annotations

from typing import Mapping, NamedTuple


class DocumentedParameter(NamedTuple):
    """One entry of a data file: `section.key`, its value, unit and the reason."""

    name: str
    value: float
    unit: str
    why: str


def documented(raw: Mapping) -> list[DocumentedParameter]:
    """A parsed TOML file's `[section] key = {value, unit, why}` entries, in file order."""
    return [DocumentedParameter(f"{s}.{k}", float(v["value"]), str(v["unit"]), str(v["why"]))
            for s, table in raw.items() for k, v in table.items()]
