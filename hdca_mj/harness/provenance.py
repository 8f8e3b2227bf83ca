"""Provenance: what made an output, recorded in it (report.md's footer, NAME.json, run.json,
coefficients files).

The command line, the package version and git commit (when the package runs from a checkout,
with a dirty flag), the versions of mujoco, dm-control and numpy, Python and the platform, and
a SHA-256 of every input file (domain, experiment files with their bases, world). The hashes
come from `hdca_mj.harness.fingerprint.file_digest`, the one the resume hashes use. Provenance is
never part of a `config_hash`: it says where a result came from, not what determines it, so
it never stops `--resume` from reusing a result.
"""
from __future__ import annotations

import functools
import platform
import shlex
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Iterable, Mapping

import hdca_mj
from hdca_mj.harness.fingerprint import file_digest
from hdca_mj.util.resources import data_dir

_PACKAGE = Path(hdca_mj.__file__).resolve().parent


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


@functools.lru_cache(maxsize=1)
def git_state() -> dict | None:
    """{commit, dirty} of the checkout the package runs from, or None (an installed wheel,
    no git, or not a repository)."""
    root = _PACKAGE.parent
    if not (root / ".git").exists():
        return None
    try:
        run = lambda *a: subprocess.run(["git", "-C", str(root), *a], capture_output=True,
                                        text=True, timeout=10, check=True).stdout
        commit = run("rev-parse", "HEAD").strip()
        dirty = bool(run("status", "--porcelain", "--untracked-files=no").strip())
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": dirty}


@functools.lru_cache(maxsize=1)
def _environment() -> dict:
    return {"package": "hdca-mujoco", "version": hdca_mj.__version__, "git": git_state(),
            "mujoco": _version("mujoco"), "dm-control": _version("dm-control"),
            "numpy": _version("numpy"), "python": platform.python_version(),
            "platform": platform.platform()}


def world_file(world=None) -> list[Path]:
    """The world's files (manifest, MJCF, courier template; default: the office)."""
    from hdca_mj.suite.world import load_world
    return list(load_world(world).files())


def record(inputs: Mapping[str, Path | str | Iterable]) -> dict:
    """The provenance of an output made from `inputs` ({label: path, or a list of paths})."""
    files = {}
    for label, paths in inputs.items():
        for i, p in enumerate([paths] if isinstance(paths, (str, Path)) else list(paths)):
            p = Path(p)
            files[label if i == 0 else f"{label}[{i}]"] = {"path": str(p),
                                                           "sha256": file_digest(p, full=True)}
    return {"command": command_line(), **_environment(), "inputs": files}


def command_line() -> str:
    """The command as typed: `hdca ...` (also when run as `python -m hdca_mj.cli`, whose
    argv[0] is the package's __main__.py)."""
    name = Path(sys.argv[0]).name
    return shlex.join(["hdca" if name == "__main__.py" else name, *sys.argv[1:]])


def experiment_inputs(exp) -> dict:
    """The input files of an experiment: the domain, the experiment file and its bases, the
    world (and, with world events, their values: assets/events.toml)."""
    inputs = {"domain": exp.domain.path, "experiment": list(exp.sources),
              "world": world_file(exp.world)}
    if getattr(exp, "events", ()):
        inputs["world events"] = data_dir("assets") / "events.toml"
        from hdca_mj.suite.requests import requests_of
        if requests_of(exp.events):
            inputs["requests"] = data_dir("assets") / "requests.toml"
    return inputs



def experiments_inputs(names: Iterable[str | Path], **extra) -> dict:
    """The input files of several experiments (a sweep's, the atlas's), each under its
    name, merged with `extra` ({label: path})."""
    from hdca_mj.harness.spec import load_experiment
    inputs: dict = {}
    for name in names:
        exp = load_experiment(name)
        for label, paths in experiment_inputs(exp).items():
            inputs[f"{label} ({exp.path.stem})"] = paths
    return {**inputs, **extra}

def markdown_footer(prov: Mapping) -> str:
    """report.md's footer: the provenance as a short list."""
    git = prov.get("git")
    where = (f"git {git['commit'][:12]}{' (dirty: uncommitted changes)' if git['dirty'] else ''}"
             if git else "not from a git checkout")
    lines = ["---", "", "**Provenance.** "
             f"`{prov['command']}`; hdca-mujoco {prov['version']}, {where}; mujoco "
             f"{prov['mujoco']}, dm-control {prov['dm-control']}, numpy {prov['numpy']}, "
             f"Python {prov['python']}; {prov['platform']}.", "",
             "| input | file | SHA-256 |", "|---|---|---|"]
    for label, f in prov["inputs"].items():
        lines.append(f"| {label} | `{f['path']}` | `{f['sha256'][:16]}` |")
    return "\n".join(lines) + "\n"
