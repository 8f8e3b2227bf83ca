"""`hdca ablate`: what carries each result.

Every file of experiments/ablations/ is an experiment (usually `base = "baseline.toml"`, the
5.3 experiment from the 16 intersections) with one mechanism switched off in data (an agent
kind's field or a `[domain.mechanisms]` switch, see `hdca_mj.agent.mechanisms`). They are run
together on one worker pool (`experiments.run_experiments`), each to DIR/ablations/NAME.*; the
table "what carries each result" (per variant: every claim, its figure and whether it holds,
the mean completion times, the transitions the tie-break decided) goes to DIR/ablations.md
and into DIR/report.md, beside `hdca reproduce`'s sections.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from hdca_mj.util.resources import data_dir

SECTION = "what carries each result"


def ablation_files(folder: Path | None = None) -> list[Path]:
    """The ablation experiments, baseline first, then by name."""
    folder = folder or data_dir("experiments") / "ablations"
    files = sorted(folder.glob("*.toml"))
    return sorted(files, key=lambda p: (p.stem != "baseline", p.stem))


def _cell(claim: dict) -> str:
    ours = claim["ours"]
    if claim["holds"] is None:
        return f"{ours} (r)"
    return ours if claim["holds"] else f"**{ours} ✗**"


def table(results: list[dict]) -> str:
    """The Markdown table: one row per variant, one column per claim of the first result
    (the baseline), then the mean completion times and the tie-break count."""
    if not results:
        return ""
    claim_ids = [c["id"] for c in results[0]["claims"]]
    names = {c["id"]: c["id"] for c in results[0]["claims"]}
    agents = list(results[0]["agents"])
    head = (["variant", "claims held"] + [names[i] for i in claim_ids]
            + [f"mean {a} (s)" for a in agents] + ["tie-break decided"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in results:
        by_id = {c["id"]: c for c in r["claims"]}
        held = [c for c in r["claims"] if c["holds"] is not None]
        cells = [f"{r.get('variant') or r['experiment']} (`{r['experiment']}`)",
                 f"{sum(c['holds'] for c in held)}/{len(held)}"]
        cells += [_cell(by_id[i]) if i in by_id else "-" for i in claim_ids]
        summary = r["summary"]
        cells += [str(summary.get(a, {}).get("mean_completion_s", "-")) for a in agents]
        cells.append(", ".join(f"{a} {s.get('tie_break_decided', 0)}"
                               for a, s in summary.items()))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown(results: list[dict], footer: str = "") -> str:
    claims = results[0]["claims"] if results else []
    legend = "; ".join(f"`{c['id']}`: {c['claim']} (paper {c['paper']})" for c in claims)
    out = ["## What carries each result", "",
           "Each row is an experiment of `experiments/ablations/` with one mechanism switched "
           "off (the first row: none). A figure in bold with ✗ is a claim that does not hold "
           "there; (r) is reported without a threshold. Mean completion times over the test "
           "runs; tie-break decided: deliberated transitions whose first task the tie-break "
           "rule chose, per agent. Details: `ablations/NAME.md`.", "",
           table(results), "", f"Claims: {legend}.", ""]
    if footer:
        out += [footer, ""]
    return "\n".join(out)


def run(out_dir: Path, workers: int = 2, resume: bool = False,
        progress: Callable[[str], None] = print, files: list[Path] | None = None) -> list[dict]:
    from hdca_mj.harness import experiments
    files = files if files is not None else ablation_files()
    return experiments.run_experiments(files, out_dir / "ablations", workers=workers,
                                       resume=resume, progress=progress)
