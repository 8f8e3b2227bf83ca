"""Shared fixtures: the paper's three experiments, run once per test session; the OpenGL
capability rendering tests need."""
import os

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


# `make test` runs the suite on two pytest-xdist workers (`-n 2 --dist loadgroup`). Each test
# file is one group, so a file's module fixtures are built once; the tests that use the
# session's reproduction are one group, so it is run once; every test that starts Ray is in
# one group, so no two Ray clusters start on the machine at the same time.
REPRODUCTION_GROUP, RAY_GROUP = "reproduction", "ray"

# Ray starts its task workers at niceness 15 (its `worker_niceness`): beside the other
# xdist worker, at niceness 0, they would get almost no CPU (a 10 s test took 130 s). The
# tests' Ray workers run at the tests' own priority.
os.environ.setdefault("RAY_worker_niceness", "0")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:
        if "reproduction" in getattr(item, "fixturenames", ()):
            group = REPRODUCTION_GROUP
        elif item.get_closest_marker("ray") is not None:
            group = RAY_GROUP
        else:
            group = item.nodeid.split("::", 1)[0]
        item.add_marker(pytest.mark.xdist_group(group))
