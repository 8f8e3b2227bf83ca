"""Plots: valid PNGs of the documented pixel size (1200 x 900), written atomically."""
import struct


from hdca_mj import rollout
from hdca_mj.outputs import plots
from hdca_mj.agent.domain import load_domain

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def png_size(path):
    data = path.read_bytes()[:24]
    assert data[:8] == PNG_MAGIC
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_documented_size():
    assert plots.PIXELS == (1200, 900)


def test_activation_plot_of_a_real_run(tmp_path):
    domain = load_domain()
    result, _ = rollout.run_errands(domain, "AR", "I12", time_limit=5.0)
    path = tmp_path / "sub" / "trace.png"
    plots.activation_plot(result.trace, domain, result.record, path)
    assert png_size(path) == plots.PIXELS
    assert [p.name for p in path.parent.iterdir()] == ["trace.png"]


def test_activation_plot_without_transitions(tmp_path):
    domain = load_domain()
    result, _ = rollout.run_errands(domain, "ANR", "I00", time_limit=2.0)
    record = dict(result.record, transitions=[])
    plots.activation_plot(result.trace, domain, record, tmp_path / "t.png")
    assert png_size(tmp_path / "t.png") == plots.PIXELS


def test_learning_curve_synthetic(tmp_path):
    log = {"method": "bi", "runs": [
        {"run": i, "completion_time_s": 120.0 - 8 * i, "pen_tasks": 2 if i < 3 else 1,
         "sequence": ["MailLetter"], "criterion_met": i == 4,
         "status": "completed" if i != 1 else "timeout"} for i in range(1, 6)]}
    log["runs"][0]["completion_time_s"] = None
    path = tmp_path / "curve.png"
    plots.learning_curve(log, path)
    assert png_size(path) == plots.PIXELS


def test_learning_curve_empty(tmp_path):
    plots.learning_curve({"method": "hebbian", "runs": []}, tmp_path / "e.png")
    assert png_size(tmp_path / "e.png") == plots.PIXELS
