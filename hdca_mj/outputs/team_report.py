"""The Markdown page of a team experiment (`hdca_mj.harness.team`): the HDCA teams' figures
beside the centralised baseline's, the claims, the command and the wall time."""
from __future__ import annotations

from hdca_mj.harness.provenance import markdown_footer


def _f(x, nd=1) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


def groups_table(result: dict) -> str:
    """One row per (agent, couriers, communication): the means over the start sets."""
    lines = ["| agent | couriers | communication | completed | makespan (s) | "
             "total distance (m) | tasks done twice | runs with none twice | "
             "idle per courier (s) | served twice by one |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for g in result["groups"]:
        comm = ("-" if g["agent"] == "greedy" or g["couriers"] == 1
                else "on" if g["communication"] else "off")
        sd = "" if g["makespan_sd_s"] is None else f" ± {g['makespan_sd_s']:.1f}"
        lines.append(
            f"| {g['agent']} | {g['couriers']} | {comm} | {g['completed']}/{g['runs']} | "
            f"{_f(g['makespan_mean_s'])}{sd} | {_f(g['total_distance_mean_m'])} | "
            f"{_f(g['tasks_done_twice_mean'], 2)} | {g['runs_without_twice']}/{g['runs']} | "
            f"{_f(g['idle_mean_s'])} | {_f(g['served_twice_by_one_mean'], 2)} |")
    return "\n".join(lines) + "\n"


def requests_table(result: dict) -> str:
    """With requests over time: one row per group, its requests pooled."""
    lines = ["| agent | couriers | communication | runs all served | requests | served | "
             "mean wait (s) | worst wait (s) | contested | contested share |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for g in result["groups"]:
        comm = ("-" if g["agent"] == "greedy" or g["couriers"] == 1
                else "on" if g["communication"] else "off")
        lines.append(
            f"| {g['agent']} | {g['couriers']} | {comm} | {g['runs_all_served']}/{g['runs']} "
            f"| {g['requests']} | {g['requests_served']} | {_f(g['mean_wait_s'])} | "
            f"{_f(g['worst_wait_s'])} | {g['contested']} | {_f(g['contested_share'], 3)} |")
    return "\n".join(lines) + "\n"


def claims_table(result: dict) -> str:
    lines = ["| claim | | figure | expected | holds |", "|---|---|---|---|---|"]
    for c in result["claims"]:
        mark = {True: "yes", False: "**no**", None: "-"}[c["holds"]]
        lines.append(f"| `{c['id']}` | {c['claim']} | {c['ours']} | {c['bound']} | {mark} |")
    return "\n".join(lines) + "\n"


def markdown(result: dict) -> str:
    s = result["settings"]
    parts = [f"# Team experiment {result['experiment']}", "",
             result.get("description", ""), "",
             f"World {result['world']}, domain {result['domain']}; {s['start_sets']} seeded "
             f"random start sets (seed {s['seed']}; a team of n takes the first n starts of a "
             f"set); time limit {s['time_limit_s']:g} s; communication range "
             f"{s['communication_range_m']}; team.claimed_intention "
             f"{s['claimed_intention_per_s']:g} /s. Baseline: {s['baseline'] or 'none'} "
             "(centralised greedy nearest-errand assignment, the same navigator). "
             f"{len(result['runs'])} team runs in {result['wall_s']:.0f} s wall "
             f"({result['workers']} worker(s)).", "",
             "Makespan: when the team's last errand was served (mean ± sd over the start "
             "sets). Total distance: the couriers' paths until each finished (parking "
             "excluded). Tasks done twice: errands a second courier went to serve after a "
             "teammate had served them (the suite served each once). Idle: time a courier "
             "stood yielding a teammate's task, plus the time from its finish to the "
             "makespan. Served twice by one: a courier serving a second task of one errand "
             "itself (the paper's redundant pen task; the suite serves it).", "",
             "## Figures", "", groups_table(result)]
    if result["groups"] and "requests" in result["groups"][0]:
        parts += ["## Requests", "",
                  "Every request of the group's runs pooled. Wait: arrival to service. "
                  "Contested: another courier went for it (was on its target's task between "
                  "its arrival and its service, not standing while it yielded the task to a "
                  "teammate's claim).", "", requests_table(result)]
    parts += ["## Claims", "",
             claims_table(result)]
    prov = result.get("provenance")
    if prov:
        parts += ["", markdown_footer(prov)]
    return "\n".join(parts) + "\n"
