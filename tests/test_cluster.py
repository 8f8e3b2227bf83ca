"""An experiment on a multi-node Ray cluster started on this machine
(`ray.cluster_utils.Cluster`: a head and a worker node, one CPU each), the worker node killed
(no grace) while it runs a test run: Ray retries the runs it held (`jobs.MAX_RETRIES`) on the
head, and every output is identical to the serial run's (tests/golden/compare.py: provenance
and config_hash aside, every JSON file bit for bit). The cluster tests with the serial run's
coefficients (its training is the serial one's), so that its time goes to the test runs."""
import sys
import threading
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ray, pytest.mark.slow]

ray = pytest.importorskip("ray", reason="the sweep extra (Ray)")
from ray.cluster_utils import Cluster  # noqa: E402

from hdca_mj.harness import experiments, jobs  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
from compare import compare_dirs  # noqa: E402

# One training run, then 2 agents x 2 starts: four test runs to share between two nodes.
EXPERIMENT = """
[experiment]
section = "5.2"
method = "bi"
description = "one training run, three starts: for the multi-node test"
learner = "ABI"
agents = ["ABI", "ANBI"]

[training]
start = [0.0, 4.0]
max_runs = 1

[testing]
starts = ["I12", "I31"]
seeds = [0]
time_limit = 150.0

[[claims]]
id = "done"
claim = "every run completes"
agent = "*"
predicate = "completed"
min = 1.0
"""


def _kill_when_it_runs(task: str, cluster, node, runs_dir: Path, killed: list,
                       stop: threading.Event) -> None:
    """Removes `node` (no grace: its raylet and workers are killed) as soon as one of its
    workers runs the Ray task `task` (the worker's process title); records how many test
    runs were written by then, the raylet's and the worker's pids."""
    import psutil
    from ray._private import ray_constants
    raylet = psutil.Process(node.all_processes[ray_constants.PROCESS_TYPE_RAYLET][0].process.pid)
    while not stop.is_set():
        for proc in raylet.children(recursive=True):
            try:
                title = proc.cmdline()[:1]
            except psutil.Error:
                continue
            if title == ["ray::" + task]:
                written = [p for p in runs_dir.glob("*.json")
                           if not p.name.endswith(".path.json")] if runs_dir.is_dir() else []
                cluster.remove_node(node, allow_graceful=False)
                killed += [len(written), raylet.pid, proc.pid]
                return
        time.sleep(0.01)


def test_a_killed_node_of_a_cluster_changes_no_result(tmp_path):
    path = tmp_path / "multinode.toml"
    path.write_text(EXPERIMENT)
    serial = experiments.run_experiment(path, tmp_path / "serial", workers=1)
    n_runs = len(serial["runs"])
    assert n_runs == 4
    coefficients = tmp_path / "serial" / "multinode.coefficients.json"

    cluster = Cluster(initialize_head=True,
                      head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        worker = cluster.add_node(num_cpus=1, include_dashboard=False)
        cluster.wait_for_nodes()
        engine = jobs.RayEngine(address=cluster.address)
        try:
            assert engine.cpus == 2 and len([n for n in ray.nodes() if n["Alive"]]) == 2
            out = tmp_path / "cluster"
            stop, killed = threading.Event(), []
            killer = threading.Thread(target=_kill_when_it_runs, args=(
                "run_job", cluster, worker, out / "multinode.runs", killed, stop))
            killer.start()
            try:
                result = experiments.run_experiments(
                    [path], out, engine=engine, learned_paths={"multinode": coefficients})[0]
            finally:
                stop.set()
                killer.join()
            assert killed and killed[0] < n_runs, "the node was not killed mid-run"
            import psutil      # the node's raylet and the worker running a test run: gone
            assert not any(psutil.pid_exists(pid) and psutil.Process(pid).status() !=
                           psutil.STATUS_ZOMBIE for pid in killed[1:])
        finally:
            engine.close()
    finally:
        cluster.shutdown()
    # Every file the cluster wrote (the coefficients were given, not written) is the serial
    # run's: each run record and path, and the result (training log, summaries, claims).
    comparison = compare_dirs(tmp_path / "serial", out)
    assert comparison.missing == {"multinode.coefficients.json": "NEW"}
    assert not comparison.differ, comparison.lines()
    assert len(comparison.identical) == 2 * n_runs + 1
    assert result["runs"] == serial["runs"] and result["claims"] == serial["claims"]
