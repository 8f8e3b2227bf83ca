"""Output folders as data: `load_runs(folder)`, a tidy table of every run an output folder
holds (one row per run record), for analysis in Python.

Run records are found at any depth: `NAME.runs/KEY.json` (an experiment's test runs, written
by `hdca experiment`, `reproduce`, `ablate`) and `run.json` (`hdca run`); path files
(`.path.json`) and results are not runs. Each row is the record's scalar fields and a few
derived ones:

  experiment         the experiment (the NAME of NAME.runs), or None for `hdca run`
  file               the record's path relative to the folder
  agent, start, seed, status, reason, completion_time_s, errands_done, redundant_count,
  deliberations, min_clearance_m, wall_contact_steps, world, domain, schema
  sequence           the task sequence, joined by " > "
  n_tasks            how many tasks the run did

With pandas installed (`pip install pandas`; not a dependency) `as_frame=True` gives a
DataFrame; the default is a list of dicts, which `pandas.DataFrame(rows)` also takes."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hdca_mj.outputs.schemas import start_label

SCALARS = ("agent", "start", "seed", "status", "reason", "completion_time_s", "errands_done",
           "redundant_count", "deliberations", "min_clearance_m", "wall_contact_steps",
           "world", "domain", "schema")


def _row(record: dict, experiment: str | None, file: str) -> dict[str, Any]:
    row: dict[str, Any] = {"experiment": experiment, "file": file}
    for key in SCALARS:
        value = record.get(key)
        if key == "redundant_count" and value is None:
            value = record.get("pen_tasks")          # records written before the rename
        if key == "start" and isinstance(value, list):   # a record before hdca-run/2
            value = start_label(value)     # one type: a name or "x,y"
        row[key] = value
    sequence = record.get("sequence") or []
    row["sequence"] = " > ".join(sequence)
    row["n_tasks"] = len(sequence)
    return row


def load_runs(folder: str | Path, as_frame: bool = False):
    """Every run record under `folder`, one row each, sorted by file. A file that is not a
    readable run record is skipped (a half-written file never exists: writes are atomic)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: not a folder (an output folder of hdca is needed)")
    rows = []
    for path in sorted(folder.rglob("*.json")):
        name = path.name
        if name.endswith(".path.json"):
            continue
        if path.parent.name.endswith(".runs"):
            experiment = path.parent.name[:-len(".runs")]
        elif name == "run.json":
            experiment = None
        else:
            continue
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(record, dict) and "agent" in record and "status" in record:
            rows.append(_row(record, experiment, path.relative_to(folder).as_posix()))
    if as_frame:
        import pandas as pd
        return pd.DataFrame(rows)
    return rows
