"""Learning (paper, section 4): Hebbian (eq. 4) and belief-intention (eqs. 5-6) rules.

  eq. 4  at every timestep, for target ground concepts a != b both > 0:
             k_ab <- k_ab + beta_b / c1
         (k_ab: scalar part sigma_ab of the coefficient on I_b in dI_a/dt; beta_b: the
         activation of ground concept b; c1: a scaling constant)
  eq. 6  after each training run that missed its criterion, for every a != b:
             k_ab <- k_ab [1 + r_ab (gamma - 1)]     (and likewise k_abbar)
         r_ab = 0 leaves k_ab alone; gamma > 1 strengthens links and never flips a sign.

Graded ground links (the graded_ground extension, not the paper's): Hebbian, from a
demonstrator's choices. At each deliberation of the demonstrator (AR) at where it stands, with
the graded ground concepts Gt there and the intentions I just written back for the sequence S
it chose (earlier tasks higher):
             h_ab <- h_ab + (I_a - mean_{c in S} I_c) Gt_b / c_g     for a in S, every b
         (pre: graded ground concept b; post: intention a, centred over the sequence, so
         the links learned from one choice add nothing to the sum of the intentions; c_g:
         `graded_ground.learning_scale`). Over all demonstrations the pre side is centred
         too (the covariance form of the Hebbian rule, `graded_links`):
             h_ab = sum_i post_ia (Gt_ib - mean_i Gt_i b) / c_g
         so that an order the demonstrator keeps from every place (a task it puts first
         from everywhere) is not learned as a preference of every place: the initial
         intentions hold that; h holds what differs between places. A learner with these
         links and the extension on gets, at a place like one the demonstrator chose from,
         an input that raises the tasks it put first there.

Stopping criteria: BI stops at the first run with exactly one pen task (one task of a
redundant pair); HBI at the first run that has exactly one and takes no less time than the
run before it. The Hebbian training route ends where the route ends.

Learned coefficients are saved as JSON (`learned_dict`, read back by `load_learned`, which
validates the whole file) together with the training log, the `config_hash` of what made
them (`hdca_mj.harness.fingerprint`) and the `content_hash` of the coefficients themselves (a
file changed after training is refused; a file without one, written before it existed or by
hand, is taken as it is, with a note from the command line), and composed into an agent's
coefficients by `coefficients_for`.
The Hebbian training route (5.1) is `hdca_mj.agent.hebbian_route`.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal, Mapping

import numpy as np

from pydantic import Field

from hdca_mj.agent.domain import AgentKind, Coefficients, Domain, DomainError
from hdca_mj.util.hashing import digest
from hdca_mj.util.schema import Strict, parse

FORMAT = "hdca-learned-coefficients/1"


def hebbian_update(sigma: np.ndarray, ground: np.ndarray, c1: float) -> None:
    """Eq. 4, in place: sigma_ab += G_b / c1 for every pair a != b with G_a, G_b > 0."""
    active = ground > 0.0
    if np.count_nonzero(active) < 2:
        return
    pair = np.outer(active, active)
    np.fill_diagonal(pair, False)
    sigma += pair * (ground[None, :] / c1)


def graded_update(graded_links: np.ndarray, graded: np.ndarray, intentions: np.ndarray,
                  sequence, scale: float) -> None:
    """The graded ground links' Hebbian rule (module docstring), in place: for the tasks of
    the deliberated `sequence`, h_ab += (I_a - mean_S I) Gt_b / scale."""
    seq = np.asarray(list(sequence), dtype=int)
    if len(seq) < 2:
        return
    post = intentions[seq] - intentions[seq].mean()
    graded_links[seq] += np.outer(post, graded) / scale


def graded_links(products: np.ndarray, post_sum: np.ndarray, pre_sum: np.ndarray,
                 count: int, scale: float) -> np.ndarray:
    """The covariance form of the graded rule over `count` demonstrated choices: from the
    sums of post Gt^T (`products`, already divided by `scale`, as `graded_update` adds
    them), of post and of Gt, h = products - post_sum pre_sum^T / (count scale)."""
    if count == 0:
        return products.copy()
    return products - np.outer(post_sum, pre_sum) / (count * scale)


def bi_update(coefficients: Coefficients, gamma: float) -> None:
    """Eq. 6, in place, on the belief and belief-bar coefficients (a != b)."""
    r = coefficients.redundancy * (1.0 - np.eye(len(coefficients.redundancy)))
    factor = 1.0 + r * (gamma - 1.0)
    coefficients.belief *= factor
    coefficients.belief_bar *= factor


def redundant_count(done_tasks: list[str], domain: Domain) -> int:
    """How many tasks of the domain's redundancy sets a run did, over all sets."""
    redundant = {domain.tasks[a] for a in np.flatnonzero(domain.coefficients.redundancy.any(1))}
    return sum(1 for t in done_tasks if t in redundant)


def per_set_counts(done_tasks: list[str], domain: Domain) -> list[int]:
    """How many tasks of each redundancy set a run did (in the domain's set order)."""
    done = set(done_tasks)
    return [sum(1 for a in members if domain.tasks[a] in done)
            for members in domain.redundancy_sets]


def _one_of_each(redundant) -> bool:
    counts = redundant if isinstance(redundant, (list, tuple)) else [redundant]
    return all(c == 1 for c in counts)


def bi_criterion_met(redundant) -> bool:
    """BI stopping criterion: the run did exactly one of the redundant tasks (of each
    redundancy set, given the per-set counts)."""
    return _one_of_each(redundant)


def hbi_criterion_met(redundant, time: float | None, previous_time: float | None) -> bool:
    """HBI stopping criterion: exactly one task of each redundancy set and no faster than
    the run before (a run that did not finish, `time` None, never meets it)."""
    return (_one_of_each(redundant) and time is not None and previous_time is not None
            and time >= previous_time)


def coefficients_for(domain: Domain, kind: AgentKind,
                     learned: Mapping[str, Any] | None) -> Coefficients:
    """The coefficients an agent of `kind` runs with: the domain's, with the learned parts
    its learning kinds call for (sigma for hebbian; belief links for bi)."""
    coefficients = domain.coefficients.copy()
    if not kind.learning:
        return coefficients
    if learned is None:
        raise DomainError(f"agent {kind.name} uses learned coefficients ({', '.join(kind.learning)})"
                          ": pass a coefficients file (training writes one)")
    for part in kind.learning:
        if part not in learned["learning"]:
            raise DomainError(f"agent {kind.name} needs {part} coefficients; the file has "
                              f"{', '.join(learned['learning']) or 'none'}")
    if "hebbian" in kind.learning:
        coefficients.sigma = np.array(learned["sigma"], dtype=float)
    if "bi" in kind.learning:
        coefficients.belief = np.array(learned["belief"], dtype=float)
        coefficients.belief_bar = np.array(learned["belief_bar"], dtype=float)
    if kind.mechanisms.graded_ground and learned.get("graded") is not None:
        coefficients.graded = np.array(learned["graded"], dtype=float)
    return coefficients


# The keys a learned-coefficients file's `content_hash` covers: the coefficients an agent
# runs with (and which rules learned them); `graded` when the file has it.
CONTENT_KEYS = ("learning", "sigma", "belief", "belief_bar")


def content_hash(learned: Mapping) -> str:
    """The hash of the learned coefficients themselves (what a run uses of them): written
    with the file as `content_hash`, checked by `load_learned`, and part of the config hash
    of every test run made with them."""
    keys = CONTENT_KEYS + (("graded",) if learned.get("graded") is not None else ())
    return digest({k: learned[k] for k in keys})


def content_problem(learned: Mapping) -> str | None:
    """Why a learned-coefficients dict's coefficients do not match its `content_hash` (edited
    after training), or None: they match, or the file has none (written before
    content_hash existed; `load_learned` takes such a file as it is)."""
    written = learned.get("content_hash")
    if written is None or written == content_hash(learned):
        return None
    return (f"content_hash: the coefficients ({', '.join(CONTENT_KEYS)}"
            f"{', graded' if learned.get('graded') is not None else ''}) no longer match the "
            f"hash written with them ({written}; they hash to {content_hash(learned)}): the "
            "file was changed after training; valid choices are the file as training wrote "
            "it, or coefficients trained again (hdca train)")


def learned_dict(domain: Domain, coefficients: Coefficients, learning: list[str],
                 log: Mapping[str, Any], config_hash: str | None = None,
                 graded: np.ndarray | None = None) -> dict:
    out = {"format": FORMAT, "domain": domain.name, "tasks": list(domain.tasks),
           "learning": list(learning), "sigma": coefficients.sigma.tolist(),
           "belief": coefficients.belief.tolist(),
           "belief_bar": coefficients.belief_bar.tolist(), "training": dict(log)}
    if graded is not None:      # the graded_ground extension's learned links
        out["graded"] = np.asarray(graded).tolist()
    if config_hash is not None:
        out["config_hash"] = config_hash
    out["content_hash"] = content_hash(out)
    return out


class LearnedFile(Strict):
    """The learned-coefficients file (JSON), as `learned_dict` writes it."""

    format: str
    domain: str
    tasks: list[str]
    learning: list[Literal["hebbian", "bi"]]
    sigma: list[list[float]]
    belief: list[list[float]]
    belief_bar: list[list[float]]
    graded: list[list[float]] | None = None    # the graded_ground extension (learned links)
    training: dict[str, Any] = Field(default_factory=dict)
    config_hash: str | None = None
    content_hash: str | None = None            # content_hash() of the coefficients (optional)
    provenance: dict[str, Any] | None = None   # hdca_mj.harness.provenance (never hashed)


def load_learned(path: str | Path, domain: Domain) -> dict:
    """Reads and checks a learned-coefficients file against the domain (every key, the
    matrices' shapes, signs and the stability of the cognitive step with them)."""
    try:
        with open(path) as f:
            data = json.load(f)
    except FileNotFoundError:
        raise DomainError(f"{path}: no such coefficients file") from None
    except IsADirectoryError:
        raise DomainError(f"{path}: is a folder, not a coefficients file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DomainError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise DomainError(f"{path}: format: expected {FORMAT!r}")
    parse(LearnedFile, data, str(path), DomainError)
    problem = content_problem(data)
    if problem:
        raise DomainError(f"{path}: {problem}")
    if data.get("tasks") != list(domain.tasks):
        raise DomainError(f"{path}: tasks: {data.get('tasks')} do not match the domain's "
                          f"{list(domain.tasks)}")
    n = len(domain.tasks)
    base = domain.coefficients
    for key in ("sigma", "belief", "belief_bar", "graded"):
        if key == "graded" and data.get(key) is None:
            continue
        try:
            arr = np.asarray(data.get(key), dtype=float)
        except ValueError:  # ragged rows
            arr = np.zeros(0)
        if arr.shape != (n, n) or not np.all(np.isfinite(arr)):
            raise DomainError(f"{path}: {key}: a finite {n}x{n} matrix is needed")
        if key in ("belief", "belief_bar") and np.any(np.sign(arr) * np.sign(getattr(base, key)) < 0):
            raise DomainError(f"{path}: {key}: BI learning never flips a sign (eq. 6)")
    if np.any(np.diag(np.asarray(data["sigma"])) != 0):
        raise DomainError(f"{path}: sigma: the diagonal must be 0 (self terms are not sigma)")
    from hdca_mj.agent import stability
    coefficients = base.copy()
    coefficients.sigma = np.asarray(data["sigma"], dtype=float)
    if data.get("graded") is not None:
        coefficients.graded = np.asarray(data["graded"], dtype=float)
    problem = stability.check(coefficients, domain.param("cognition", "dt"), domain.tasks,
                              domain.desires, domain.param("cognition", "ground_boost"))
    if problem:
        raise DomainError(f"{path}: sigma: {problem}")
    return data
