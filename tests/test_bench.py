"""`hdca bench` writes its figures in the agreed format (speed is measured there, never
asserted by a timed test)."""
import json

import pytest

from hdca_mj.studies import bench

pytestmark = pytest.mark.slow


def test_bench_quick_writes_every_figure(tmp_path):
    bench.run(tmp_path, quick=True, progress=lambda s: None)
    figures = json.loads((tmp_path / "bench.json").read_text())["figures"]
    names = {f["name"] for f in figures}
    assert {"suite_step_ratio", "rollout_ratio", "video_fps"} <= names
    for f in figures:
        assert set(f) >= {"name", "value", "unit", "goal"}
        assert f["value"] > 0
