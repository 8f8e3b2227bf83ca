"""`hdca sensitivity`: the atlas of which reconstructed parameter breaks which claim.

Every reconstructed parameter (each {value, unit, why} entry of the domain file, at the value
each experiment gives it: the experiment files' overrides are these same entries) is changed
alone, to 0.8 and 1.25 times its value, and the experiment is run again (5.3; with `all`,
also 5.1 and 5.2) on the sweep engine. Rules of the change:
  * a 0/1 switch (unit "0 or 1") is flipped instead;
  * a parameter at 0 moves by ZERO_STEP of its unit, down and up;
  * a whole-number parameter is rounded (a change that rounds to the value itself is skipped);
  * a value the model does not accept is skipped, with the reason: the domain file's own
    validation (signs, ranges, gamma > 1, ...) and, for activations, the range [-10, 10];
  * a parameter that is not a number (a range "always"), or one that acts only with several
    couriers (`SEVERAL_COURIERS`: traffic, team), is skipped, with the reason.
The experiments run without their extra starts (the hallway midpoints of 5.3, whose figures
carry no threshold); `seeds` (optional) replaces the experiments' test seeds (headings), e.g.
(0,) for the one-heading atlas of the README. Outputs: OUT/atlas.md, OUT/atlas.png, OUT/atlas.json, OUT/points/.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from hdca_mj.harness import experiments, provenance
from hdca_mj.studies import sweep
from hdca_mj.agent.domain import DomainError
from hdca_mj.util.atomic import atomic_path, write_json_atomic, write_text_atomic

FACTORS = (0.8, 1.25)
# Sections of the domain file whose parameters act only with several couriers: the atlas's
# experiments have one (team experiments are not among them), so a change there would run
# the baseline again; they are skipped with this reason.
SEVERAL_COURIERS = {"traffic": "acts only with several couriers (hdca_mj.agent.traffic)",
                    "team": "acts only with team errands of several couriers (hdca_mj.agent.team)"}
ZERO_STEP = 0.1  # in the parameter's unit: the change of a parameter whose value is 0
ACTIVATION_BOUND = 10.0


def changes(name: str, unit: str, base) -> list[tuple[str, object]]:
    """The changes of one parameter: (label, new value)."""
    if unit == "0 or 1" and base in (0, 1):
        return [("flipped", 1 - int(base))]
    if base == 0:
        return [(f"-{ZERO_STEP:g}", -ZERO_STEP), (f"+{ZERO_STEP:g}", ZERO_STEP)]
    out = []
    for f in FACTORS:
        v = base * f
        out.append((f"x{f:g}", int(round(v)) if isinstance(base, int) else round(float(v), 12)))
    return out


def chosen_parameters(names: list[str] | None, raw=None) -> list[str]:
    """The parameters the atlas changes: every reconstructed parameter of the domain file
    (None), or `names` (dotted names; a bare coefficient name gets its `coefficients.`
    prefix), in file order; an unknown name is an error naming the valid ones."""
    every = sweep.domain_parameter_names(raw)
    if names is None:
        return every
    chosen = set()
    for n in names:
        full = sweep.resolve_name(n, f"--params {n}")
        if full not in every:
            raise sweep.SweepError(f"--params {n}: not a parameter of the domain file; valid "
                                   f"choices are {', '.join(every)}")
        chosen.add(full)
    return [n for n in every if n in chosen]


def plan(experiment_names: list[str], seeds: tuple[int, ...] | None = None,
         parameters: list[str] | None = None) -> tuple[list[sweep.Point], list[dict]]:
    """The atlas's points (the baseline first) and the skipped changes with their reasons;
    `seeds` (if given) are the test seeds of every cell; `parameters` (if given) the
    parameters changed (default: every one)."""
    exp_paths = [str(experiments.experiment_path(n).resolve()) for n in experiment_names]
    raw = sweep.domain_raw()
    points = [sweep.Point(0, "baseline", {}, [sweep.make_cell(p, {}) for p in exp_paths],
                          {"parameter": None, "change": "baseline"})]
    for c in points[0].cells:
        c.extra_starts, c.seeds = False, seeds
    skipped = []
    for name in chosen_parameters(parameters, raw):
        unit = str(sweep.parameter_table(raw, name)["unit"])
        per_exp = {p: sweep.base_value(p, name) for p in exp_paths}
        section = name.split(".", 1)[0]
        not_a_number = next((b for b in per_exp.values()
                             if isinstance(b, bool) or not isinstance(b, (int, float))), None)
        if section in SEVERAL_COURIERS or not_a_number is not None:
            reason = (SEVERAL_COURIERS[section] if section in SEVERAL_COURIERS
                      else f"{not_a_number!r} is not a number")
            skipped.extend({"parameter": name, "change": "x0.8, x1.25",
                            "experiment": Path(p).stem, "value": base, "reason": reason}
                           for p, base in per_exp.items())
            continue
        labels: dict[str, list] = {}
        for p, base in per_exp.items():
            for label, v in changes(name, unit, base):
                labels.setdefault(label, []).append((p, base, v))
        for label, cells_spec in labels.items():
            cells = []
            for p, base, v in cells_spec:
                exp = Path(p).stem
                reason = None
                if v == base:
                    reason = f"rounds to its own value {base}"
                elif unit == "activation" and abs(v) > ACTIVATION_BOUND:
                    reason = f"{v:g} is outside the activation range [-10, 10]"
                cell = sweep.make_cell(p, {name: v})
                cell.extra_starts, cell.seeds = False, seeds
                if reason is None:
                    try:
                        sweep.build_experiment(cell, overrides_source=f"{name} {label}")
                    except DomainError as e:  # the message after the file names
                        reason = str(e).split(f"{name} {label}: ", 1)[-1]
                if reason is not None:
                    skipped.append({"parameter": name, "change": label, "experiment": exp,
                                    "value": v, "reason": reason})
                    continue
                cells.append(cell)
            if cells:
                points.append(sweep.Point(len(points), f"{name} {label}",
                                          {name: cells[0].values[name]}, cells,
                                          {"parameter": name, "change": label}))
    return points, skipped


def run(out_dir: str | Path, all_experiments: bool = False, workers: int = 2,
        address: str | None = None, resume: bool = False, serial: bool = False,
        say: Callable[[str], None] = print, tty: bool | None = None,
        experiment_names: list[str] | None = None, engine=None,
        seeds: tuple[int, ...] | None = None, parameters: list[str] | None = None) -> dict:
    names = experiment_names or (["hebbian", "bi", "hbi"] if all_experiments else ["hbi"])
    points, skipped = plan(names, seeds, parameters)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    n_params = len({p.meta["parameter"] for p in points if p.meta["parameter"]} |
                   {s["parameter"] for s in skipped})
    say(f"sensitivity: {n_params} parameters, {len(points) - 1} changes on "
        f"{', '.join(names)} (+ the baseline), {len(skipped)} changes skipped"
        + (f"; test seeds {', '.join(map(str, seeds))}" if seeds is not None else ""))
    own = engine is None
    if own:
        engine = sweep.InlineEngine() if serial else sweep.RayEngine(workers, address)
    t0 = time.perf_counter()
    try:
        summaries = sweep.run_points(points, out_dir, engine, resume, say, tty)
    finally:
        if own:
            engine.close()
    doc = atlas_document([experiments.experiment_path(n).stem for n in names], summaries,
                         skipped)
    doc["wall_s"] = round(time.perf_counter() - t0, 1)
    doc["provenance"] = provenance.record(provenance.experiments_inputs(names))
    write_json_atomic(out_dir / "atlas.json", doc)
    write_text_atomic(out_dir / "atlas.md", atlas_markdown(doc))
    atlas_plot(doc, out_dir / "atlas.png")
    say(doc["summary"])
    say(f"wrote {out_dir / 'atlas.md'}, {out_dir / 'atlas.png'}, {out_dir / 'atlas.json'}")
    return doc


def _claim_columns(summaries: list[dict], names: list[str]) -> list[tuple[str, str, str]]:
    """(experiment, claim id, claim text) of every claim with a threshold, from the baseline."""
    base = summaries[0]["experiments"]
    cols = []
    for exp in names:
        r = base.get(exp, {})
        for c in r.get("claims", []):
            if c["holds"] is not None:
                cols.append((exp, c["id"], c["claim"]))
    return cols


def atlas_document(names: list[str], summaries: list[dict], skipped: list[dict]) -> dict:
    cols = _claim_columns(summaries, names)
    rows = []
    for s in summaries:
        cells = {}
        for exp, cid, _ in cols:
            r = s["experiments"].get(exp)
            if r is None:
                cells[f"{exp}:{cid}"] = {"holds": None, "ours": "skipped"}
            elif "error" in r:
                cells[f"{exp}:{cid}"] = {"holds": False, "ours": f"error: {r['error']}"}
            else:
                c = next(c for c in r["claims"] if c["id"] == cid)
                cells[f"{exp}:{cid}"] = {"holds": c["holds"], "ours": c["ours"]}
        rows.append({"parameter": s.get("parameter"), "change": s.get("change"),
                     "values": s["values"], "cells": cells})
    baseline = rows[0]
    base_held = [k for k, c in baseline["cells"].items() if c["holds"]]
    broken: dict[str, list[str]] = {k: [] for k in base_held}
    for row in rows[1:]:
        for key in base_held:
            if row["cells"][key]["holds"] is False:
                broken[key].append(f"{row['parameter']} {row['change']}")
    survive = [k for k in base_held if not broken[k]]
    broken = {k: v for k, v in broken.items() if v}
    harmless = sum(all(row["cells"][k]["holds"] is not False for k in base_held)
                   for row in rows[1:])
    text = (f"{len(survive)} of {len(cols)} claims hold at the baseline and under every change "
            f"({len(base_held)} hold at the baseline); {harmless} of the {len(rows) - 1} "
            f"changes break no claim ({len(skipped)} changes skipped)")
    failing = [k for k in baseline["cells"] if k not in base_held]
    if failing:
        text += f"; failing at the baseline: {', '.join(failing)}"
    if broken:
        text += "; broken: " + "; ".join(f"{k} by {', '.join(v)}" for k, v in broken.items())
    return {"experiments": names, "columns": [{"key": f"{e}:{c}", "experiment": e, "id": c,
                                               "claim": t} for e, c, t in cols],
            "rows": rows, "skipped": skipped, "survive": survive, "broken": broken,
            "summary": text}


def _headline(doc: dict) -> str:
    return doc["summary"].split("; failing")[0].split("; broken")[0]


def atlas_markdown(doc: dict) -> str:
    cols = doc["columns"]
    lines = ["# Sensitivity atlas", "",
             f"Each reconstructed parameter alone at x0.8 and x1.25 of its value (0/1 switches "
             f"flipped; zero values moved by {ZERO_STEP:g}; whole numbers rounded) on "
             f"{', '.join(doc['experiments'])}. A cell: the claim's measured figure, "
             "**bold** where the claim fails.", "",
             f"**{_headline(doc)}.**", ""]
    if doc["broken"]:
        lines += ["Which changes break which claim:", ""]
        for k, v in doc["broken"].items():
            lines.append(f"- `{k}`: {', '.join(f'`{x}`' for x in v)}")
        lines.append("")
    lines.append("| parameter | change | value | " + " | ".join(c["key"] for c in cols) + " |")
    lines.append("|---" * (len(cols) + 3) + "|")
    for row in doc["rows"]:
        vals = ", ".join(sweep.fmt_value(v) for v in row["values"].values()) or "-"
        cells = []
        for c in cols:
            cell = row["cells"][c["key"]]
            ours = cell["ours"].split(";")[0].split(" (")[0].replace(" completed", "")
            cells.append(f"**{ours}**" if cell["holds"] is False else ours)
        lines.append(f"| `{row['parameter'] or 'baseline'}` | {row['change']} | {vals} | "
                     + " | ".join(cells) + " |")
    lines.append("")
    if doc["skipped"]:
        lines += ["Skipped changes (values the model does not accept):", ""]
        for s in doc["skipped"]:
            lines.append(f"- `{s['parameter']}` {s['change']} on {s['experiment']} "
                         f"({sweep.fmt_value(s['value'])}): {s['reason']}")
        lines.append("")
    lines += ["Claims:", ""] + [f"- `{c['key']}`: {c['claim']}" for c in cols]
    if "wall_s" in doc:
        lines += ["", f"Wall time of this invocation {doc['wall_s']:.0f} s (resumed points cost none)."]
    text = "\n".join(lines) + "\n"
    if doc.get("provenance"):
        text += "\n" + provenance.markdown_footer(doc["provenance"])
    return text


def atlas_plot(doc: dict, path: Path) -> None:
    """Parameter change (rows) by claim (columns): green holds, red fails, grey skipped;
    each cell labelled with the measured figure."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.colors import ListedColormap
    cols, rows = doc["columns"], doc["rows"]
    grid = np.full((len(rows), len(cols)), 2)
    for i, row in enumerate(rows):
        for j, c in enumerate(cols):
            h = row["cells"][c["key"]]["holds"]
            grid[i, j] = 2 if h is None else int(bool(h))
    fig_h = 1.6 + 0.19 * len(rows)
    fig, ax = plt.subplots(figsize=(2.2 + 1.15 * len(cols), fig_h))
    cmap = ListedColormap(["#e8796f", "#8fd18f", "#d9d9d9"])
    ax.imshow(grid, cmap=cmap, vmin=0, vmax=2, aspect="auto", interpolation="nearest")
    for i, row in enumerate(rows):
        for j, c in enumerate(cols):
            cell = row["cells"][c["key"]]
            text = (cell["ours"].split(";")[0].split(" (")[0].replace(" runs", "")
                    .replace(" completed", ""))
            if "=" in text:
                text = text.split("=")[-1].strip()
            ax.text(j, i, text[:12], ha="center", va="center", fontsize=5.5)
    ax.set_xticks(range(len(cols)))
    ax.set_xticklabels([c["key"].split(":")[1] for c in cols], rotation=40, ha="right",
                       fontsize=7)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"{r['parameter'] or 'baseline'} {r['change'] if r['parameter'] else ''}"
                        for r in rows], fontsize=5.5)
    ax.xaxis.tick_top()
    ax.xaxis.set_label_position("top")
    import textwrap
    ax.set_title("\n".join(textwrap.wrap(_headline(doc), 90)),
                 fontsize=8, pad=40)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
