"""Compare two output folders of `hdca` run for run: are the results bit-identical?

    python tests/golden/compare.py OLD_DIR NEW_DIR

OLD_DIR and NEW_DIR are folders written by `hdca reproduce`, `hdca experiment`, `hdca run`
(or the golden set, tests/golden/records/). Every JSON file under OLD_DIR, at any depth, is
compared with the file of the same relative path under NEW_DIR, and every JSON file under
NEW_DIR must be in OLD_DIR too. That covers:

  NAME.runs/KEY.json         a test run's record
  NAME.runs/KEY.path.json    where the run went (and, for one start, its activation trace)
  NAME.coefficients.json     the learned coefficients and the training log
  NAME.json                  the experiment's result: runs, summaries, claims
  run.json                   `hdca run`'s record

Files are compared as parsed JSON: the same keys (in any order: the order is cosmetic), the
same types (1 and 1.0, 0 and false are different), floats equal as their shortest repr
(exact to the bit, -0.0 differs from 0.0, NaN equals NaN), lists in order.

Ignored keys, at any depth (nothing else is ignored):

  config_hash  the resume hash (hdca_mj.fingerprint: `training_hash`, `run_hash`). It is a
               digest over the inputs and `code_version()`, which hashes the source of every
               module a run executes, with its path in the package: any edit or move of a
               module changes it, whatever the results. Written at the top of each run record
               and coefficients file, and in each run of NAME.json's `runs`/`extra_runs`.
  content_hash the digest of a coefficients file's own coefficients (learning, sigma, belief,
               belief_bar, graded), which are compared: a function of them, it differs only
               where they do, and folders written before files carried it compare with
               those written after.
  provenance   what made the output (hdca_mj.provenance): the command line, the git commit
               and dirty flag, the package, library, Python and platform versions, and the
               absolute path and SHA-256 of each input file. Where a result came from, not
               what it is (it is never hashed into config_hash either).

No other key of these files depends on the code version: the records hold the run itself
(times, tasks, transitions, clearances, positions), the coefficients the matrices and the
training log, NAME.json those plus summaries and claims computed from them.

Prints one line per file that differs (its path and the first differing key path, with both
values) or is missing from one side, then `N records identical, M differ, K missing`. Exit
code 0 if every file is identical, 1 on any difference or missing file, 2 on bad usage (a
folder that does not exist, or no JSON file in OLD_DIR).

Standard library only, and independent of the package, so that it compares the outputs of
any layout of the package.
"""
from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

IGNORED_KEYS = frozenset({"config_hash", "content_hash", "provenance"})


def json_files(folder: Path) -> list[str]:
    """Every *.json file under `folder` (any depth), as sorted POSIX paths relative to it."""
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.json")
                  if p.is_file())


def _short(value: Any, limit: int = 80) -> str:
    text = json.dumps(value, sort_keys=True) if not isinstance(value, float) else repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _kind(value: Any) -> str:
    return {dict: "object", list: "array", str: "string", bool: "bool", int: "int",
            float: "float", type(None): "null"}.get(type(value), type(value).__name__)


def _same_scalar(a: Any, b: Any) -> bool:
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return repr(a) == repr(b) or (math.isnan(a) and math.isnan(b))
    return a == b


def first_difference(old: Any, new: Any, path: str = "") -> str | None:
    """The first key path where `old` and `new` (parsed JSON) differ, with both sides, or
    None if they are identical but for IGNORED_KEYS. Keys are visited in sorted order."""
    here = path or "<top>"
    if isinstance(old, dict) and isinstance(new, dict):
        keys = sorted((set(old) | set(new)) - IGNORED_KEYS)
        for k in keys:
            sub = f"{path}.{k}" if path else k
            if k not in new:
                return f"{sub}: only in OLD ({_short(old[k])})"
            if k not in old:
                return f"{sub}: only in NEW ({_short(new[k])})"
            d = first_difference(old[k], new[k], sub)
            if d is not None:
                return d
        return None
    if isinstance(old, list) and isinstance(new, list):
        for i, (a, b) in enumerate(zip(old, new)):
            d = first_difference(a, b, f"{path}[{i}]")
            if d is not None:
                return d
        if len(old) != len(new):
            return f"{here}: length {len(old)} in OLD, {len(new)} in NEW"
        return None
    if type(old) is not type(new) and (isinstance(old, (dict, list))
                                       or isinstance(new, (dict, list))):
        return f"{here}: {_kind(old)} in OLD, {_kind(new)} in NEW"
    if not _same_scalar(old, new):
        return f"{here}: OLD {_short(old)} ({_kind(old)}), NEW {_short(new)} ({_kind(new)})"
    return None


def _load(path: Path) -> tuple[Any, str | None]:
    try:
        return json.loads(path.read_text()), None
    except (OSError, ValueError) as e:
        return None, f"unreadable ({type(e).__name__}: {e})"


@dataclass
class Comparison:
    identical: list[str] = field(default_factory=list)
    differ: dict[str, str] = field(default_factory=dict)     # file: first difference
    missing: dict[str, str] = field(default_factory=dict)    # file: "NEW" or "OLD" (absent from)

    @property
    def ok(self) -> bool:
        return bool(self.identical) and not self.differ and not self.missing

    def lines(self) -> list[str]:
        out = []
        for name in sorted(set(self.differ) | set(self.missing)):
            if name in self.differ:
                out.append(f"DIFFER  {name}: {self.differ[name]}")
            else:
                out.append(f"MISSING {name}: not in {self.missing[name]}")
        out.append(f"{len(self.identical)} records identical, {len(self.differ)} differ, "
                   f"{len(self.missing)} missing")
        return out


def compare_dirs(old_dir: str | Path, new_dir: str | Path) -> Comparison:
    """Every JSON file of two output folders, compared (see the module docstring)."""
    old_dir, new_dir = Path(old_dir), Path(new_dir)
    old_files, new_files = json_files(old_dir), json_files(new_dir)
    result = Comparison()
    for name in sorted(set(old_files) | set(new_files)):
        if name not in new_files:
            result.missing[name] = "NEW"
            continue
        if name not in old_files:
            result.missing[name] = "OLD"
            continue
        (old, err_old), (new, err_new) = _load(old_dir / name), _load(new_dir / name)
        if err_old or err_new:
            result.differ[name] = f"OLD {err_old}" if err_old else f"NEW {err_new}"
            continue
        d = first_difference(old, new)
        if d is None:
            result.identical.append(name)
        else:
            result.differ[name] = d
    return result


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] in (["-h"], ["--help"]):
        print(__doc__)
        return 0
    if len(argv) != 2:
        print("usage: python tests/golden/compare.py OLD_DIR NEW_DIR", file=sys.stderr)
        return 2
    old_dir, new_dir = Path(argv[0]), Path(argv[1])
    for d in (old_dir, new_dir):
        if not d.is_dir():
            print(f"compare: {d}: not a folder", file=sys.stderr)
            return 2
    if not json_files(old_dir):
        print(f"compare: {old_dir}: no JSON file to compare", file=sys.stderr)
        return 2
    result = compare_dirs(old_dir, new_dir)
    for line in result.lines():
        print(line)
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main())
