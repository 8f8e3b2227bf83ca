"""`hdca view`: dm-control's viewer with the HDCA policy, under Xvfb; one-line errors headless."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hdca_mj import cli

XVFB_RUN = shutil.which("xvfb-run")
HERE = Path(__file__).resolve().parent


def hdca_script() -> str:
    script = Path(sys.executable).with_name("hdca")
    return str(script) if script.exists() else shutil.which("hdca")


@pytest.mark.display
@pytest.mark.skipif(XVFB_RUN is None, reason="xvfb-run is not installed (Debian: apt-get "
                    "install xvfb): the interactive viewer needs a display")
def test_viewer_opens_under_xvfb_with_the_policy_running(tmp_path):
    shot = tmp_path / "viewer.png"
    # This process renders with EGL (MUJOCO_GL, and PYOPENGL_PLATFORM set by dm-control): the
    # viewer gets the defaults of a desktop session.
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "DISPLAY", "PYOPENGL_PLATFORM")}
    proc = subprocess.run(
        [XVFB_RUN, "-a", "-s", "-screen 0 800x600x24", sys.executable,
         str(HERE / "view_screenshot.py"), str(shot), hdca_script(),
         "--agents", "AR,ANR,AL", "--start", "I12", "--width", "800", "--height", "600"],
        env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert "viewer: policy running (AR, ANR, AL from I12)" in out, out
    assert "viewer alive when captured: True" in out, out
    assert sum("needs learned coefficients" in line for line in out.splitlines()) == 1
    from PIL import Image
    image = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert image.shape == (600, 800, 3)
    assert image.std() > 20                                     # not a blank screen
    block = (np.abs(image - [200, 172, 130]).max(axis=-1) < 40).mean()
    assert block > 0.05, block                                  # the office blocks in view


def test_view_without_a_display_is_a_one_line_error(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code = cli.main(["view", "--agents", "AR", "--start", "I12"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "display" in err and "xvfb-run" in err


def test_view_with_a_headless_gl_backend_is_a_one_line_error(monkeypatch, capsys):
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setenv("MUJOCO_GL", "egl")
    code = cli.main(["view", "--agents", "AR", "--start", "I12"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "MUJOCO_GL=egl" in err


def test_view_with_an_egl_pyopengl_platform_is_a_one_line_error(monkeypatch, capsys):
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    monkeypatch.setenv("PYOPENGL_PLATFORM", "egl")
    code = cli.main(["view", "--agents", "AR", "--start", "I12"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "PYOPENGL_PLATFORM=egl" in err


def test_gl_default_only_without_a_display():
    """MUJOCO_GL defaults to egl only where there is no display; a user's value wins."""
    code = "import hdca_mj, os; print(os.environ.get('MUJOCO_GL'))"
    base = {k: v for k, v in os.environ.items()
            if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    run = lambda env: subprocess.run([sys.executable, "-c", code], env=env, text=True,
                                     capture_output=True, check=True).stdout.strip()
    if sys.platform.startswith("linux"):
        assert run(base) == "egl"
    assert run(dict(base, DISPLAY=":0")) == "None"
    assert run(dict(base, MUJOCO_GL="osmesa")) == "osmesa"
    assert run(dict(base, DISPLAY=":0", MUJOCO_GL="egl")) == "egl"


def test_view_with_a_display_nobody_answers_is_a_one_line_error(tmp_path):
    """DISPLAY names an X server that is not there: one line, exit 2, before any training."""
    pytest.importorskip("glfw", reason="GLFW (dm_control's viewer library) is not installed")
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM",
                                                              "WAYLAND_DISPLAY")}
    env["DISPLAY"] = ":87"
    proc = subprocess.run([hdca_script(), "view", "--agents", "AR,ANR,AL", "--start", "I12"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot open the display ':87'" in lines[0], proc.stderr
    assert "training" not in proc.stdout
