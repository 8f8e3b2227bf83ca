"""The experiment harness: experiment files, training, test runs, the job engines, summaries,
claims, fingerprints, provenance.

The names most used from Python are here too (loaded on first use, so that importing one
module of the harness stays cheap):

```python
from hdca_mj import harness
al = harness.train(harness.defining_experiment("AL"))     # AL's coefficients (about 15 s)
```
"""
import importlib

_LAZY = {"train": "training", "defining_experiment": "training",
         "learned_per_agent": "training", "load_experiment": "spec",
         "run_experiment": "run", "run_experiments": "run",
         "run_realizations": "robust"}

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'hdca_mj.harness' has no attribute {name!r}")
    return getattr(importlib.import_module(f"hdca_mj.harness.{_LAZY[name]}"), name)


def __dir__():
    return sorted(set(globals()) | set(__all__))
