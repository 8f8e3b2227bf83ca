"""The golden set (tests/golden/cases.py): every record identical to the checked-in one."""
import json
import sys
from pathlib import Path

import pytest

GOLDEN = Path(__file__).resolve().parent / "golden"
sys.path.insert(0, str(GOLDEN))

import cases  # noqa: E402
from compare import first_difference  # noqa: E402


@pytest.mark.parametrize("name", [*cases.CASES, *cases.HEBBIAN])
def test_golden_record_is_unchanged(name):
    old = json.loads((cases.RECORDS / f"{name}.json").read_text())
    new = cases.run_case(name)
    assert first_difference(old, new) is None, first_difference(old, new)


def test_the_comparator_sees_a_last_bit_change():
    old = json.loads((cases.RECORDS / "AR_I12.json").read_text())
    new = json.loads(json.dumps(old))
    t = new[0]["completion_time_s"]
    new[0]["completion_time_s"] = t + t * 2.0 ** -52
    assert first_difference(old, new) is not None
    new[0]["completion_time_s"] = t
    new[0]["provenance"] = {"anything": 1}
    assert first_difference(old, new) is None
