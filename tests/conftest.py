"""Shared fixtures: the paper's three experiments, run once per test session; the OpenGL
capability rendering tests need."""
import pytest


@pytest.fixture(scope="session")
def opengl():
    """Skips (a stated missing capability) when dm_control finds no OpenGL backend for
    MUJOCO_GL (egl, osmesa or glfw); with one, any rendering error is a failure."""
    from dm_control import _render
    if _render.BACKEND is None:
        pytest.skip("no OpenGL backend for offscreen rendering (MUJOCO_GL=egl or osmesa)")
    return _render.BACKEND


@pytest.fixture(scope="session")
def reproduction(tmp_path_factory):
    """`hdca reproduce` without video: the three experiments on 2 workers (about a minute)."""
    from hdca_mj.harness import experiments
    out = tmp_path_factory.mktemp("reproduce")
    results = experiments.run_experiments(["hebbian", "bi", "hbi"], out, workers=2)
    return {r["experiment"]: r for r in results} | {"_out": out}
