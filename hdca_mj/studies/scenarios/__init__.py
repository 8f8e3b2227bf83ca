"""Scenarios: where the paper's claims generalize (`hdca scenarios SPEC --out DIR`).

`spec` reads a scenario file (experiments/scenarios/*.toml) and writes each scenario's
experiment file; `run` runs every scenario on one job engine; `table` computes, from the
scenarios' records, per claim the share of scenarios in which it holds and the conditions
under which it fails.
"""
from hdca_mj.studies.scenarios.run import announce, run_scenarios  # noqa: F401
from hdca_mj.studies.scenarios.spec import ScenarioError, load_scenarios, plan_worlds  # noqa: F401
from hdca_mj.studies.scenarios.table import scenarios_markdown, summarise  # noqa: F401
