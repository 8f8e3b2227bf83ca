"""A sweep's outputs: sweep.json (the points' summaries), sweep.md (per experiment a table
of the claims' figures at every point) and one plot per parameter."""
from __future__ import annotations

import math
from pathlib import Path

from hdca_mj.harness.provenance import markdown_footer
from hdca_mj.studies.sweep.spec import SweepSpec, fmt_value, short_name


def sweep_document(spec: SweepSpec, summaries: list[dict]) -> dict:
    return {"sweep": str(spec.path), "description": spec.description,
            "experiments": [Path(p).stem for p in spec.experiments],
            "parameters": spec.parameters, "points": summaries}


def sweep_markdown(doc: dict) -> str:
    lines = [f"# Sweep {Path(doc['sweep']).name}", "", doc.get("description", ""), "",
             f"Experiments: {', '.join(doc['experiments'])}; parameters: "
             + ", ".join(f"`{k}` = {', '.join(fmt_value(v) for v in vals)}"
                         for k, vals in doc["parameters"].items()), ""]
    for exp in doc["experiments"]:
        rows = [(p, p["experiments"].get(exp)) for p in doc["points"]]
        rows = [(p, r) for p, r in rows if r is not None]
        if not rows:
            continue
        first = next((r for _, r in rows if "error" not in r), None)
        lines += [f"## {exp}", ""]
        if first is None:
            lines += ["every point failed", ""]
            continue
        cols = [c["id"] for c in first["claims"]]
        lines.append("| point | " + " | ".join(cols) + " |")
        lines.append("|---" * (len(cols) + 1) + "|")
        for p, r in rows:
            if "error" in r:
                lines.append(f"| {p['label']} | error: {r['error']} |")
                continue
            cells = []
            for c in r["claims"]:
                mark = {True: "holds", False: "**fails**", None: ""}[c["holds"]]
                cells.append(f"{c['ours']}{' ' + mark if mark else ''}")
            lines.append(f"| {p['label']} | " + " | ".join(cells) + " |")
        lines.append("")
    if "wall_s" in doc:
        lines.append(f"Wall time {doc['wall_s']:.1f} s.")
    text = "\n".join(lines) + "\n"
    if doc.get("provenance"):
        text += "\n" + markdown_footer(doc["provenance"])
    return text


def _kind(doc: dict, exp: str, fid: str) -> str:
    for p in doc["points"]:
        for f in p["experiments"].get(exp, {}).get("figures", []):
            if f["id"] == fid:
                return f["kind"]
    return "count"


def sweep_plots(doc: dict, out_dir: Path) -> list[str]:
    """One PNG per parameter: every figure of every experiment against the value, the
    claim's threshold band shaded; other parameters (if any) as separate lines."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from hdca_mj.util.atomic import atomic_path
    written = []
    for param in doc["parameters"]:
        others = [q for q in doc["parameters"] if q != param]
        panels = []  # (experiment, figure id, label, lo, hi)
        for exp in doc["experiments"]:
            for p in doc["points"]:
                r = p["experiments"].get(exp, {})
                if "figures" in r:
                    for f in r["figures"]:
                        if (exp, f["id"]) not in [(a, b) for a, b, *_ in panels]:
                            panels.append((exp, f["id"], f["label"], f["lo"], f["hi"]))
                    break
        if not panels:
            continue
        ncol = min(3, len(panels))
        nrow = math.ceil(len(panels) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.0 * nrow), squeeze=False)
        for ax, (exp, fid, label, lo, hi) in zip(axes.flat, panels):
            series: dict[tuple, list] = {}
            for p in doc["points"]:
                r = p["experiments"].get(exp, {})
                f = next((f for f in r.get("figures", []) if f["id"] == fid), None)
                if f is None or f["value"] is None or not math.isfinite(f["value"]):
                    continue
                key = tuple((q, p["values"][q]) for q in others)
                claim = next((c for c in r["claims"] if c["id"] == f["claim"]), None)
                holds = claim["holds"] if claim else (f["value"] == f["lo"])
                series.setdefault(key, []).append((p["values"][param], f["value"], holds))
            for key, pts in series.items():
                pts.sort(key=lambda t: t[0])
                xs, ys = [a for a, _, _ in pts], [b for _, b, _ in pts]
                lab = ", ".join(f"{short_name(q)}={fmt_value(v)}" for q, v in key) or None
                line, = ax.plot(xs, ys, "-", label=lab, lw=1.2)
                for x, y, h in pts:
                    ax.plot(x, y, "o" if h is not False else "X", ms=5 if h is not False else 7,
                            color=line.get_color() if h is not False else "tab:red")
            if _kind(doc, exp, fid) == "count":
                from matplotlib.ticker import MaxNLocator
                ys = [y for pts in series.values() for _, y, _ in pts]
                ys += [v for v in (lo, hi) if v is not None]
                if ys:
                    ax.set_ylim(min(ys) - 1, max(ys) + 1)
                ax.yaxis.set_major_locator(MaxNLocator(integer=True))
            if lo is not None:
                ax.axhspan(lo, hi if hi != lo else lo, color="tab:green", alpha=0.15)
                ax.axhline(lo, color="tab:green", lw=1, ls="--")
                if hi != lo:
                    ax.axhline(hi, color="tab:green", lw=1, ls="--")
            ax.set_title(f"{exp}: {label}", fontsize=9)
            ax.set_xlabel(param, fontsize=8)
            ax.tick_params(labelsize=8)
            ax.grid(alpha=0.3)
            if others and len(series) > 1:
                ax.legend(fontsize=6)
        for ax in list(axes.flat)[len(panels):]:
            ax.axis("off")
        fig.suptitle(f"{Path(doc['sweep']).name}: figures against {param} "
                     "(green band: the claim's threshold; red X: the claim fails)", fontsize=10)
        fig.tight_layout()
        name = f"{param}.png"
        with atomic_path(out_dir / name, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        written.append(name)
    return written

