"""The golden set: closed-loop runs whose records guard refactors.

A change meant to keep behaviour (a move, a split, a rename of code) keeps every one of these
records identical to the bit; `tests/test_golden.py` reruns them and compares with the
checked-in `tests/golden/records/*.json` by `compare.first_difference`. A change of
arithmetic is judged by the claims instead (the measured results page, docs/measured/pages/results.md),
and regenerates the set with

    python tests/golden/cases.py            # rewrite tests/golden/records/
    python tests/golden/cases.py --check    # compare only (what the test does)

stating in its commit why the records moved.

The cases cover what a refactor of the package can break: each agent kind that needs no
training, both shipped worlds, world events (a blocked hallway, a closed target), three
couriers in one scene, headings other than east, Hebbian learning. Each record is the run record (`rollout.run_record`)
plus a SHA-256 digest of the activation trace, so the cognitive system is covered to the
bit as well as the path."""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RECORDS = HERE / "records"
sys.path.insert(0, str(HERE))

# name: (kinds, start, start_yaw, world, domain file or None, events or None)
CASES = {
    "AR_I12": (["AR"], "I12", 0.0, None, None, None),
    "ANR_I00": (["ANR"], "I00", 1.0, None, None, None),
    "ANH_I33": (["ANH"], "I33", -2.0, None, None, None),
    "ANBI_I30": (["ANBI"], "I30", 0.3, None, None, None),
    "AR_point": (["AR"], (13.7, 6.4), -0.7, None, None, None),
    "AR_clinic_I02": (["AR"], "I02", 0.0, "clinic", "tasks/clinic_rounds.toml", None),
    "AR_hallway_blocked": (["AR"], "I12", 0.0, None, None,
                           [{"type": "hallway_blocked", "hallway": ["I13", "I23"],
                             "from": 0.0, "until": 40.0}]),
    "ANR_payroll_closed": (["ANR"], "I03", 0.0, None, None,
                           [{"type": "target_closed", "target": "payroll", "until": 45.0}]),
    "together_AR_ANR_ANBI": (["AR", "ANR", "ANBI"], "I12", 0.5, None, None, None),
}
# Hebbian learning (eq. 4) during one AR run (what HBI training does on each run): the record
# plus a digest of the learned sigma. name: (kind, start, c1)
HEBBIAN = {"AR_I21_hebbian": ("AR", "I21", 75000.0)}


def _digest(trace) -> str:
    h = hashlib.sha256()
    for key in sorted(trace):
        value = np.ascontiguousarray(np.asarray(trace[key]))
        h.update(key.encode())
        h.update(str(value.dtype).encode())
        h.update(str(value.shape).encode())
        h.update(value.tobytes())
    return h.hexdigest()


def run_case(name: str) -> list[dict]:
    """The records of case `name`, one per courier, as parsed JSON."""
    from hdca_mj import rollout
    from hdca_mj.agent.domain import load_domain

    if name in HEBBIAN:
        kind, start, c1 = HEBBIAN[name]
        result, agent = rollout.run_errands(load_domain(), kind, start, hebbian_c1=c1)
        record = dict(result.record)
        record["trace_sha256"] = _digest(result.trace)
        record["sigma_sha256"] = _digest({"sigma": agent.coefficients.sigma})
        return [json.loads(json.dumps(record))]
    kinds, start, yaw, world, domain_file, events = CASES[name]
    domain = load_domain(None if domain_file is None else HERE.parents[1] / domain_file)
    results = rollout.run_together(domain, kinds, start, start_yaw=yaw, world=world,
                                   events=events)
    out = []
    for r in results:
        record = dict(r.record)
        record["trace_sha256"] = _digest(r.trace)
        out.append(json.loads(json.dumps(record)))
    return out


def main(argv: list[str]) -> int:
    from compare import first_difference

    check = "--check" in argv
    RECORDS.mkdir(exist_ok=True)
    differ = 0
    for name in [*CASES, *HEBBIAN]:
        records = run_case(name)
        path = RECORDS / f"{name}.json"
        if check:
            old = json.loads(path.read_text())
            diff = first_difference(old, records)
            if diff:
                differ += 1
                print(f"{name}: {diff}")
        else:
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps(records, indent=1, sort_keys=True) + "\n")
            tmp.replace(path)
            print(f"wrote {path.relative_to(HERE.parents[1])}")
    if check:
        print(f"{len(CASES) + len(HEBBIAN) - differ} cases identical, {differ} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
