"""Shared fixtures: the paper's three experiments, run once per test session."""
import pytest


@pytest.fixture(scope="session")
def reproduction(tmp_path_factory):
    """`hdca reproduce` without video: the three experiments on 2 workers (about a minute)."""
    from hdca_mj.harness import experiments
    out = tmp_path_factory.mktemp("reproduce")
    results = experiments.run_experiments(["hebbian", "bi", "hbi"], out, workers=2)
    return {r["experiment"]: r for r in results} | {"_out": out}
