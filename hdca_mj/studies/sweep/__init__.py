"""Parameter sweeps: every point of a grid of parameter values runs experiments.

  hdca_mj.studies.sweep.spec    sweep files, parameters by name, points and cells, point hash
  hdca_mj.studies.sweep.run     the tasks, the scheduler, progress, `run_sweep` (`hdca sweep`)
  hdca_mj.studies.sweep.report  sweep.json, sweep.md and the plots

The engines are the harness's (`hdca_mj.harness.jobs`): Ray (`RayEngine`, the `sweep` extra)
or this process (`InlineEngine`); both give the same results, bit for bit.
"""
from hdca_mj.harness.jobs import InlineEngine, RayEngine
from hdca_mj.studies.sweep.report import sweep_document, sweep_markdown, sweep_plots
from hdca_mj.studies.sweep.run import (Progress, n_tests, one_line, point_summary, run_points,
                                       run_sweep, sweep_test_run, sweep_training)
from hdca_mj.studies.sweep.spec import (EXPERIMENT_FIELDS, Cell, Point, SweepError, SweepSpec,
                                        available_sweeps, base_value, build_experiment,
                                        domain_parameter_names, domain_raw, fmt_value,
                                        load_sweep, make_cell, name_parts, parameter_table,
                                        point_hash, resolve_name, short_name, sweep_path)

__all__ = ["EXPERIMENT_FIELDS", "Cell", "InlineEngine", "Point", "Progress", "RayEngine",
           "SweepError", "SweepSpec", "available_sweeps", "base_value", "build_experiment",
           "domain_parameter_names", "domain_raw", "fmt_value", "load_sweep", "make_cell",
           "n_tests", "name_parts", "one_line", "parameter_table", "point_hash",
           "point_summary", "resolve_name", "run_points", "run_sweep", "short_name",
           "sweep_document", "sweep_markdown", "sweep_path", "sweep_plots", "sweep_test_run",
           "sweep_training"]
