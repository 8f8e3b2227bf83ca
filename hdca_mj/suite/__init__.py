"""Courier worlds as a dm-control suite (knows MuJoCo, knows no BDI).

Shape of `dm_control.suite`: every domain module holds `SUITE = containers.TaggedTasks()` of
environment factories; this package collects them. One domain, `courier` (`courier.py`):
differential-drive couriers running errands in any world (the paper's office by default,
the clinic, or a world file of yours: `task_kwargs={"world": ...}`).

```python
from hdca_mj import suite
env = suite.load("courier", "errands", task_kwargs={"start": "I00", "n_robots": 2})
```

The modules: `courier` (the domain and its task factory), `physics` (`Physics`, the only code
that knows MJCF names), `task` (`Errands`: observation, action, service, reward), `sensing`
(what the sensors see of the boxes), `kernels` (the compiled observation and action),
`world` (world files), `events` (world events).
"""
from __future__ import annotations

import collections
import inspect
import warnings

from hdca_mj.suite import courier

# Every imported module with a SUITE is a domain.
_DOMAINS = {name: module for name, module in dict(locals()).items()
            if inspect.ismodule(module) and hasattr(module, "SUITE")}
# Old domain names that still load, with a DeprecationWarning.
_ALIASES = {"office": "courier"}


def _get_tasks(tag):
    """(domain name, task name) pairs, all of them or those with `tag`."""
    result = []
    for domain_name in sorted(_DOMAINS):
        domain = _DOMAINS[domain_name]
        tasks = domain.SUITE if tag is None else domain.SUITE.tagged(tag)
        for task_name in tasks.keys():
            result.append((domain_name, task_name))
    return tuple(result)


def _get_tasks_by_domain(tasks):
    result = collections.defaultdict(list)
    for domain_name, task_name in tasks:
        result[domain_name].append(task_name)
    return {k: tuple(v) for k, v in result.items()}


# A sequence of all (domain name, task name) pairs.
ALL_TASKS = _get_tasks(tag=None)
BENCHMARKING = _get_tasks("benchmarking")
EXTRA = tuple(sorted(set(ALL_TASKS) - set(BENCHMARKING)))
# Domain name -> its task names.
TASKS_BY_DOMAIN = _get_tasks_by_domain(ALL_TASKS)


def load(domain_name, task_name, task_kwargs=None, environment_kwargs=None):
    """An environment of the suite: `load("courier", "errands", task_kwargs={...})`.

    Args:
      domain_name: a domain of the suite (see `TASKS_BY_DOMAIN`).
      task_name: a task of that domain.
      task_kwargs: optional dict of keyword arguments for the task factory (for courier/errands:
        world (a world's name, manifest or MJCF path; default the paper's office), start,
        n_robots, start_yaw, control_timestep, service_radius, terminate_when_done,
        normalized_actions, time_limit, random; see `courier.errands`).
      environment_kwargs: optional dict of keyword arguments for `control.Environment`.

    Raises:
      ValueError: unknown domain or task (the message names the valid choices), or a bad
        task keyword argument.
    """
    return build_environment(domain_name, task_name, task_kwargs, environment_kwargs)


def build_environment(domain_name, task_name, task_kwargs=None, environment_kwargs=None):
    """Same as `load`."""
    if domain_name in _ALIASES:
        warnings.warn(f"suite domain {domain_name!r} is deprecated: use "
                      f"{_ALIASES[domain_name]!r}", DeprecationWarning, stacklevel=3)
        domain_name = _ALIASES[domain_name]
    if domain_name not in _DOMAINS:
        raise ValueError(f"domain {domain_name!r}: valid choices are "
                         f"{', '.join(sorted(_DOMAINS))}")
    domain = _DOMAINS[domain_name]
    if task_name not in domain.SUITE:
        raise ValueError(f"task {task_name!r} of domain {domain_name!r}: valid choices are "
                         f"{', '.join(domain.SUITE.keys())}")
    task_kwargs = dict(task_kwargs or {})
    if environment_kwargs is not None:
        task_kwargs["environment_kwargs"] = environment_kwargs
    return domain.SUITE[task_name](**task_kwargs)
