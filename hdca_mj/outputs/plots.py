"""Plots (matplotlib, Agg backend, no display): activation traces and learning curves.

Both figures have a fixed size: 12 x 9 inches at dpi 100, i.e. PNGs of exactly
1200 x 900 pixels (`FIGSIZE`, `DPI`, `PIXELS`). Files are written atomically (a temp file in
the same folder, then os.replace).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from hdca_mj.util.atomic import atomic_path

FIGSIZE = (12.0, 9.0)   # inches
DPI = 100
PIXELS = (int(FIGSIZE[0] * DPI), int(FIGSIZE[1] * DPI))   # (width, height) = (1200, 900)


def _plt():
    import matplotlib
    if matplotlib.get_backend().lower() != "agg":
        matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path) -> None:
    """Saves fig as a PNG of exactly PIXELS (no tight bbox), atomically."""
    plt = _plt()
    try:
        with atomic_path(path, suffix=".tmp.png") as tmp:
            fig.savefig(tmp, dpi=DPI, format="png")
    finally:
        plt.close(fig)


def _mode_label(tasks, m: int) -> str:
    if m == -1:
        return "finished"
    if m == -2:
        return "start"
    return tasks[m] if 0 <= m < len(tasks) else str(m)


def activation_plot(trace: Mapping, domain, record: Mapping, path) -> None:
    """Intentions, desires and beliefs over time (three stacked panels), as a 1200x900 PNG.

    Mode transitions are vertical lines annotated with the new mode: solid where the agent
    deliberated, dotted where it did not (from record["transitions"] when present, else from
    the trace's mode column). Beliefs are -10 (not done) / +10 (done): each task's belief is
    drawn as a step line and its "done" time is marked.
    """
    plt = _plt()
    t = np.asarray(trace["time"], dtype=float)
    values = np.asarray(trace["values"], dtype=float).reshape(len(t), -1)
    names = [str(n) for n in trace["names"]]
    tasks = tuple(domain.tasks)
    col = {n: i for i, n in enumerate(names)}

    fig, axes = plt.subplots(3, 1, figsize=FIGSIZE, dpi=DPI, sharex=True)
    groups = (("intentions", [f"I.{x}" for x in tasks]),
              ("desires", [f"D.{x}" for x in domain.desires]),
              ("beliefs (done = +10)", [f"B.{x}" for x in tasks]))
    cmap = plt.get_cmap("tab10")
    for ax, (title, elems) in zip(axes, groups):
        for i, e in enumerate(elems):
            if e not in col:
                continue
            y = values[:, col[e]] if len(t) else np.array([])
            label = e.split(".", 1)[1]
            if title.startswith("beliefs"):
                # Offset the (identical) -10/+10 levels slightly so every line shows.
                off = (i - (len(elems) - 1) / 2) * 0.35
                ax.step(t, y + off, where="post", color=cmap(i), lw=1.6, label=label)
                done = np.nonzero(y > 0)[0]
                if done.size:
                    td = t[done[0]]
                    ax.plot([td], [10 + off], "o", color=cmap(i), ms=6)
                    right = len(t) and td > t[0] + 0.75 * (t[-1] - t[0])
                    ax.annotate(f"{label} done {td:.1f}s", (td, 10 + off),
                                xytext=(-4 if right else 4, -14 - 11 * i),
                                textcoords="offset points", fontsize=8, color=cmap(i),
                                ha="right" if right else "left")
            else:
                ax.plot(t, y, color=cmap(i), lw=1.6, label=label)
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_ylim(-12, 12)
        ax.set_ylabel(title)
        ax.grid(alpha=0.25)
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, framealpha=0.9,
                  borderaxespad=0.0)

    # Mode transitions.
    transitions = list(record.get("transitions") or [])
    marks = []
    if transitions:
        for tr in transitions:
            target = tr.get("to", tr.get("target"))
            label = (target if isinstance(target, str) else
                     _mode_label(tasks, int(target)) if target is not None else "?")
            marks.append((float(tr.get("time", 0.0)), label, bool(tr.get("deliberated"))))
    elif "mode" in trace and len(t):
        mode = np.asarray(trace["mode"], dtype=int)
        for i in np.nonzero(np.diff(mode))[0] + 1:
            marks.append((float(t[i]), _mode_label(tasks, int(mode[i])), False))
    for tm, label, delib in marks:
        for ax in axes:
            ax.axvline(tm, color="crimson" if delib else "0.35",
                       ls="-" if delib else ":", lw=1.2 if delib else 1.0, alpha=0.8)
        axes[0].annotate(label + (" (deliberated)" if delib else ""), (tm, 10.5),
                         xytext=(2, 0), textcoords="offset points", rotation=90,
                         fontsize=7, va="top", ha="left",
                         color="crimson" if delib else "0.25")
    axes[-1].set_xlabel("simulated time (s)")
    ct = record.get("completion_time_s")
    ct_s = f"{ct:.1f} s" if isinstance(ct, (int, float)) else "not finished"
    fig.suptitle(f"{record.get('agent', '?')} from {record.get('start', '?')}: "
                 f"{record.get('status', '?')}, completion time {ct_s}   "
                 "(vertical lines: mode changes; solid red = deliberated)", fontsize=12)
    fig.subplots_adjust(left=0.07, right=0.86, top=0.93, bottom=0.06, hspace=0.08)
    _save(fig, path)


def learning_curve(training_log: Mapping, path) -> None:
    """Completion time and redundant-task count (over every redundancy set) per training
    run (two panels), as a 1200x900 PNG.

    Runs whose criterion was met are marked with a star; runs that did not complete are
    drawn as hollow markers.
    """
    plt = _plt()
    runs = list(training_log.get("runs") or [])
    n = np.array([int(r.get("run", i + 1)) for i, r in enumerate(runs)], dtype=int)
    ct = np.array([np.nan if r.get("completion_time_s") is None
                   else float(r["completion_time_s"]) for r in runs], dtype=float)
    redundant = np.array([float(r.get("redundant_count", r.get("pen_tasks", np.nan)))
                          for r in runs], dtype=float)
    names = next((list(r["redundant_by_set"]) for r in runs if r.get("redundant_by_set")), [])
    met = np.array([bool(r.get("criterion_met")) for r in runs], dtype=bool)
    ok = np.array([r.get("status", "completed") == "completed" for r in runs], dtype=bool)

    fig, (a1, a2) = plt.subplots(2, 1, figsize=FIGSIZE, dpi=DPI, sharex=True)
    for ax, y, label in ((a1, ct, "completion time (s)"), (a2, redundant,
                                                     f"{'/'.join(names) or 'redundant'} tasks")):
        if len(n):
            ax.plot(n, y, "-", color="0.5", lw=1.0)
            ax.plot(n[ok], y[ok], "o", color="tab:blue", ms=6, label="completed")
            if np.any(~ok):
                ax.plot(n[~ok], y[~ok], "o", mfc="none", color="tab:red", ms=7,
                        label="not completed")
            if np.any(met):
                ax.plot(n[met], y[met], "*", color="gold", mec="k", ms=16,
                        label="criterion met")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if len(n):
            ax.legend(loc="best", fontsize=9)
    for i in np.nonzero(met)[0][:1]:
        a1.annotate(f"criterion met (run {n[i]})", (n[i], ct[i]), xytext=(8, 8),
                    textcoords="offset points", fontsize=9)
    a2.yaxis.get_major_locator().set_params(integer=True)
    a2.xaxis.get_major_locator().set_params(integer=True)
    a2.set_xlabel("training run")
    method = training_log.get("method", "?")
    fig.suptitle(f"learning curve ({method}): {len(runs)} training runs", fontsize=13)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.07, hspace=0.08)
    _save(fig, path)


# Agent colours: the video's courier colours for AR, ANR, AL (its courier order), then others.
AGENT_COLORS = {"AR": "#d91a1a", "ANR": "#1a40e6", "AL": "#1ab326", "AH": "#8e44ad",
                "ANH": "#e67e22", "ABI": "#8b5a2b", "ANBI": "#16a5a5"}
def _default_world_map():
    import hdca_mj  # noqa: F401  (MUJOCO_GL before mujoco)
    from hdca_mj import suite
    return suite.load("courier", "errands", task_kwargs={"start_yaw": 0.0}).physics.world_map()


def _draw_world(ax, world_map, served_counts=None, n_runs=None):
    from matplotlib.patches import Rectangle
    for box in world_map["obstacles"]:
        (cx, cy), (hx, hy) = box["center"], box["half_size"]
        name = box["name"]
        color = ("#c8b48f" if name.startswith("block") else
                 "#59606e" if name.startswith("wall") else "black")
        ax.add_patch(Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color=color, lw=0, zorder=1))
    for target, t in world_map["targets"].items():
        sx, sy = t["site"]
        ax.add_patch(Rectangle((sx - 0.3, sy - 0.3), 0.6, 0.6, facecolor="gold",
                               edgecolor="black", lw=1.0, zorder=5))
        ax_, ay = t["approach"]
        label = t.get("map_label") or target
        if served_counts is not None:
            label += f"\nserved {served_counts.get(target, 0)}/{n_runs}"
        # Labels on a block near the target (off the hallways the paths use).
        lx, ly = t.get("label_at") or (sx, sy)
        ax.annotate(label, (sx, sy), xytext=(lx, ly), fontsize=8, ha="center", va="center",
                    zorder=7, fontweight="bold",
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.4", alpha=0.9),
                    arrowprops=dict(arrowstyle="-", color="0.3", lw=0.8))
    (xlo, ylo), (xhi, yhi) = world_map["interior"]
    ax.set_xlim(xlo - 0.6, xhi + 0.6)
    ax.set_ylim(ylo - 0.6, yhi + 0.6)
    ax.set_aspect("equal")
    ax.set_facecolor("#efede8")
    xs = sorted({round(v[0], 6) for v in world_map["intersections"].values()})
    ys = sorted({round(v[1], 6) for v in world_map["intersections"].values()})
    ax.set_xticks(xs)
    ax.set_yticks(ys)
    ax.tick_params(labelsize=7)


def trajectory_map(runs, agents, path, title: str = "", world_map=None, domain=None) -> None:
    """The office from above, one panel per agent: every run's path in the agent's colour
    from its start (hollow circle), where it was serviced (filled dots; per target the number
    of runs served there) and where it deliberated (black x). A PNG of 6 x 6.6 inches per
    panel at dpi 100.

    Args:
      runs: (agent, run record, path summary or None) triples (`experiments.path_summary`);
        runs without a path are counted in the panel title but not drawn.
      agents: the panel order.
      world_map: the world's (default: the office); domain: the tasks' targets (default:
        the default domain's).
    """
    plt = _plt()
    world_map = world_map or _default_world_map()
    if domain is None:
        from hdca_mj.agent.domain import load_domain
        domain = load_domain()
    task_target = dict(zip(domain.tasks, domain.targets))
    n = max(1, len(agents))
    fig, axes = plt.subplots(1, n, figsize=(6.0 * n, 6.6), dpi=DPI, squeeze=False)
    for ax, agent in zip(axes[0], agents):
        mine = [(rec, p) for a, rec, p in runs if a == agent]
        counts: dict[str, int] = {}
        for rec, _ in mine:
            for task in set(rec["sequence"]):
                target = task_target.get(task)
                if target:
                    counts[target] = counts.get(target, 0) + 1
        _draw_world(ax, world_map, counts, len(mine))
        color = AGENT_COLORS.get(agent, "tab:gray")
        drawn = 0
        for rec, p in mine:
            if not p or not p.get("xy"):
                continue
            xy = np.asarray(p["xy"], dtype=float)
            ax.plot(xy[:, 0], xy[:, 1], "-", color=color, lw=1.4, alpha=0.45, zorder=3)
            ax.plot(xy[0, 0], xy[0, 1], "o", mfc="white", mec=color, ms=5, mew=1.2, zorder=4)
            served = [s for s in p.get("served", []) if s[1] is not None]
            if served:
                s = np.array([[v[1], v[2]] for v in served], dtype=float)
                ax.plot(s[:, 0], s[:, 1], "o", color=color, mec="black", mew=0.6, ms=6,
                        zorder=6)
            delib = [d for d in p.get("deliberated", []) if d[0] is not None]
            if delib:
                d = np.asarray(delib, dtype=float)
                ax.plot(d[:, 0], d[:, 1], "x", color="black", ms=6, mew=1.4, zorder=6)
            drawn += 1
        runs_word = "run" if len(mine) == 1 else "runs"
        ax.set_title(f"{agent}: {len(mine)} {runs_word} ({drawn} drawn)", fontsize=11, color=color,
                     fontweight="bold")
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], color="0.3", lw=1.5, label="path"),
               Line2D([], [], ls="", marker="o", mfc="white", mec="0.3", label="start"),
               Line2D([], [], ls="", marker="o", color="0.5", mec="black", label="serviced"),
               Line2D([], [], ls="", marker="x", color="black", mew=1.4, label="deliberated"),
               Line2D([], [], ls="", marker="s", mfc="gold", mec="black", label="target")]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=9, frameon=False)
    if title:
        fig.suptitle(title, fontsize=12)
    fig.subplots_adjust(left=0.04, right=0.99, top=0.9, bottom=0.1, wspace=0.12)
    _save(fig, path)
