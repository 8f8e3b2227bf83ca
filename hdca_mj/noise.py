"""Noise: seeded perturbations of what a courier senses and does (assets/noise.toml).

Off by default: without a `Noise` nothing here is used, and every run is the deterministic
one. A `Noise` is a level of assets/noise.toml (`numerical`: a start jitter of about a
millimetre; `default`: the default noise levels) and a realization seed; one realization of
a run draws its noise from a NumPy Generator seeded from (realization, start, heading seed)
(and the training run's number), so a run's noise is the same serial or in parallel, and
independent of the other runs. Agents of the same (start, heading) in one realization get
the same draws (common random numbers: their comparison is paired).

Where each noise acts (the agent stays MuJoCo-free and noise-free):
  start jitter        `start_placement`: the start point and heading the task places the
                      courier at (the run record keeps the start as named)
  proximity, pose     `NoisyAgent`: the observation the agent reads (its target offsets, its
                      pose) is a perturbed copy; the world and the rollout's own checks see
                      the true one. The agent's trace positions are the perceived ones
  wheels              `NoisyAgent`: each wheel command times (1 + wheel_sd * N(0, 1)),
                      before the task clips it
"""
from __future__ import annotations

import dataclasses
import functools
import math
import zlib
from typing import Any, Mapping

import numpy as np

from hdca_mj.util.documented import DocumentedParameter, documented  # noqa: F401
from hdca_mj.util.resources import data_dir

PARAMETERS = ("proximity_sd", "pose_xy_sd", "pose_yaw_sd", "wheel_sd", "start_xy_sd",
              "start_yaw_sd")
LEVELS = ("numerical", "default")        # the levels `--noise` takes
SECTIONS = ("noise",) + LEVELS           # [noise]: the levels in effect by default (0)


class NoiseError(ValueError):
    """A noise file or level that is not valid (one line)."""


def noise_file():
    return data_dir("assets") / "noise.toml"


@functools.lru_cache(maxsize=1)
def _raw() -> dict:
    import tomllib
    path = noise_file()
    raw = tomllib.loads(path.read_text())
    for section in SECTIONS:
        table = raw.get(section)
        if not isinstance(table, dict):
            raise NoiseError(f"{path}: [{section}]: missing; valid sections are "
                             f"{', '.join(SECTIONS)}")
        for key in PARAMETERS:
            if key not in table:
                raise NoiseError(f"{path}: {section}.{key}: missing")
        for key, entry in table.items():
            if key not in PARAMETERS:
                raise NoiseError(f"{path}: {section}.{key}: valid choices are "
                                 f"{', '.join(PARAMETERS)}")
            v = entry.get("value") if isinstance(entry, dict) else None
            if (not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v)
                    or v < 0 or not isinstance(entry.get("unit"), str)
                    or not isinstance(entry.get("why"), str)):
                raise NoiseError(f"{path}: {section}.{key}: a table {{value, unit, why}} "
                                 "with a finite value >= 0 (a standard deviation)")
    for section in raw:
        if section not in SECTIONS:
            raise NoiseError(f"{path}: [{section}]: valid sections are {', '.join(SECTIONS)}")
    return raw


def levels(level: str) -> dict[str, float]:
    """A level's parameters {name: standard deviation} (`noise`: the defaults, all 0)."""
    if level not in SECTIONS:
        raise NoiseError(f"noise level {level!r}: valid choices are {', '.join(LEVELS)}")
    return {k: float(_raw()[level][k]["value"]) for k in PARAMETERS}


def documented_parameters() -> list[DocumentedParameter]:
    """assets/noise.toml's entries in file order, with unit and why."""
    return documented(_raw())


def _start_id(start: Any) -> int:
    """A start's share of a seed: a CRC-32 of its name or of its point's repr."""
    s = start if isinstance(start, str) else ",".join(repr(float(v)) for v in start)
    return zlib.crc32(s.encode())


@dataclasses.dataclass(frozen=True)
class Noise:
    """A noise level and a realization seed (>= 1; what tells realizations apart)."""

    level: str
    realization: int

    def __post_init__(self):
        levels(self.level)           # a NoiseError for an unknown level
        if (not isinstance(self.realization, int) or isinstance(self.realization, bool)
                or self.realization < 1):
            raise NoiseError(f"realization {self.realization!r}: a whole number >= 1")

    @property
    def parameters(self) -> dict[str, float]:
        return levels(self.level)

    def to_dict(self) -> dict:
        """What determines the draws (for run hashes and records): level, its values, seed."""
        return {"level": self.level, "realization": self.realization,
                "parameters": self.parameters}

    def fingerprint(self) -> str:
        """The hash of what determines a realization's noise: `to_dict()` and the source of
        this module (how the draws are made and applied; run hashes include it when noise
        is on, so `--resume` never reuses a run of other noise code)."""
        import hashlib
        from pathlib import Path
        h = hashlib.sha256(Path(__file__).read_bytes())
        h.update(repr(sorted(self.to_dict().items())).encode())
        return h.hexdigest()[:16]

    @classmethod
    def from_dict(cls, d: Mapping | None) -> "Noise | None":
        return None if d is None else cls(d["level"], int(d["realization"]))

    def generators(self, start: Any, seed: int, run: int | None = None,
                   courier: int | None = None
                   ) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
        """Three independent Generators (start, sensors, wheels) of one run: from
        (realization, heading seed, start) and, for a training run, its number (from 1);
        for courier `courier` of a scene of several (`rollout.run_together`), its index
        too (each courier its own draws; a lone run's are as without it)."""
        entropy = [self.realization, int(seed), _start_id(start)]
        entropy += [0] if run is None else [1, int(run)]
        if courier is not None:
            entropy += [2, int(courier)]
        return tuple(np.random.default_rng(s)
                     for s in np.random.SeedSequence(entropy).spawn(3))


def start_placement(start_xy: tuple[float, float], start_yaw: float, rng: np.random.Generator,
                    parameters: Mapping[str, float]) -> tuple[tuple[float, float], float]:
    """The jittered start: (x, y) plus N(0, start_xy_sd) per axis, the heading plus
    N(0, start_yaw_sd). Always draws three numbers (so the levels share their draws)."""
    dx, dy, dyaw = rng.standard_normal(3).tolist()
    sd, syaw = parameters["start_xy_sd"], parameters["start_yaw_sd"]
    return ((float(start_xy[0]) + sd * dx, float(start_xy[1]) + sd * dy),
            float(start_yaw) + syaw * dyaw)


class NoisyAgent:
    """An agent that reads a perturbed observation and whose wheel commands are perturbed;
    every other attribute is the agent's own (`finished`, `state`, `domain`, ...)."""

    def __init__(self, agent: Any, sensors: np.random.Generator, wheels: np.random.Generator,
                 parameters: Mapping[str, float]):
        self.agent = agent
        self._sensors = sensors
        self._wheels = wheels
        self._p = dict(parameters)
        self._k = int(getattr(agent, "courier", 0))

    def __getattr__(self, name):
        return getattr(self.agent, name)

    def perceived(self, observation: Mapping[str, np.ndarray]) -> dict:
        """A copy of `observation` whose pose and target offsets of this courier carry the
        sensor noise (the draws: pose x, y, yaw, then every target offset's x, y)."""
        p, k = self._p, self._k
        out = dict(observation)
        pose = observation["pose"].copy()
        offsets = observation["target_offset"].copy()
        draw = self._sensors.standard_normal(3 + offsets[k].size)
        pose[k, 0] += p["pose_xy_sd"] * draw[0]
        pose[k, 1] += p["pose_xy_sd"] * draw[1]
        pose[k, 2] += p["pose_yaw_sd"] * draw[2]
        offsets[k] += p["proximity_sd"] * draw[3:].reshape(offsets[k].shape)
        out["pose"], out["target_offset"] = pose, offsets
        return out

    def step(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        action = np.array(self.agent.step(self.perceived(observation)), dtype=float)
        action[:2] *= 1.0 + self._p["wheel_sd"] * self._wheels.standard_normal(2)
        return action


def wrap(agent: Any, noise: "Noise | None", sensors, wheels):
    """`agent` itself without noise, else a `NoisyAgent` on the given Generators."""
    return agent if noise is None else NoisyAgent(agent, sensors, wheels, noise.parameters)
