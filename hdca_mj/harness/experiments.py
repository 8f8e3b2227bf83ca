"""Experiments (paper, section 5): train a learner, test the agents, summarise, check claims.

The public names of the experiment harness in one place; each lives in a module of its own:

  hdca_mj.harness.spec       experiment files: schema, loading, cases, starts
  hdca_mj.harness.training   training, its hashes, learned agents on demand
  hdca_mj.harness.testing    test runs: jobs, run hash, start headings, paths
  hdca_mj.harness.jobs       the engines that run jobs (inline, process pool, Ray)
  hdca_mj.harness.summaries  summaries, confidence intervals, the result document
  hdca_mj.harness.run        run_experiments: train, test, write, resume
"""
from hdca_mj.harness.jobs import worker_count
from hdca_mj.harness.run import run_experiment, run_experiments
from hdca_mj.harness.spec import (METHODS, Experiment, available_experiments, domain_file,
                                  experiment_path, hallway_midpoints, jsonable,
                                  load_experiment, run_key, start_key, with_cases)
from hdca_mj.harness.summaries import (claim_tolerance, experiment_result,
                                       first_redundant_set, mean_ci95, redundant_sets,
                                       summarise)
from hdca_mj.harness.testing import (PATH_EVERY, STATUSES, RunJob, path_summary, run_hash,
                                     run_job, run_jobs, start_yaw, trace_start)
from hdca_mj.harness.training import (defining_experiment, learned_hash, learned_per_agent,
                                      train, train_job, training_hash)

__all__ = ["METHODS", "PATH_EVERY", "STATUSES", "Experiment", "RunJob",
           "available_experiments", "claim_tolerance", "defining_experiment", "domain_file",
           "experiment_path", "experiment_result", "first_redundant_set", "hallway_midpoints",
           "jsonable", "learned_hash", "learned_per_agent", "load_experiment", "mean_ci95",
           "path_summary", "redundant_sets", "run_experiment", "run_experiments", "run_hash",
           "run_job", "run_jobs", "run_key", "start_key", "start_yaw", "summarise", "train",
           "train_job", "trace_start", "training_hash", "with_cases", "worker_count"]
