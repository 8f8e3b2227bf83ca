"""Studies built on the harness: ablations, sweeps, the sensitivity atlas, the navigation stress test, the benchmark."""
