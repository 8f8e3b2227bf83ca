"""Markdown reports of experiments and of `hdca reproduce`; atomic text writes."""
from __future__ import annotations

import math
import re


def section_label(section: str) -> str:
    """"paper section 5.3" for a section of the paper (a number such as 5.3), "not in the
    paper" for an experiment of our own (its section a name, e.g. geo)."""
    if re.fullmatch(r"\d+(\.\d+)*", str(section or "")):
        return f"paper section {section}"
    return f"not in the paper: {section}" if section else "not in the paper"


# The office's task abbreviations, as this module had them: a deprecated name (the domain
# file's `tasks.NAME.abbreviation`, in a result's "abbreviations", is what tables use).
_OFFICE_ABBREVIATIONS = {"MailLetter": "ML", "RetrieveCheck": "RC", "GetPensFromSC": "SC",
                         "GetPensFromAO": "AO", "GetChild": "GC"}


def __getattr__(name):
    if name == "ABBREVIATIONS":
        from hdca_mj.util.deprecation import deprecated_name
        deprecated_name("hdca_mj.outputs.report.ABBREVIATIONS is deprecated: use "
                        "Domain.abbreviation(task) (tasks.NAME.abbreviation in the domain file)")
        return dict(_OFFICE_ABBREVIATIONS)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _short(tasks, abbreviations: dict) -> str:
    return "-".join(abbreviations.get(t, t) for t in tasks)


def _seq(record: dict, abbreviations: dict) -> str:
    return _short(record["sequence"], abbreviations)


def _count(record: dict):
    return record.get("redundant_count", record.get("pen_tasks"))


def _mark(holds) -> str:
    return {True: "holds", False: "**does not hold**", None: "reported"}[holds]


def claims_table(claims: list[dict]) -> str:
    lines = ["| claim | paper | ours | verdict |", "|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c['section']} {c['claim']} | {c['paper']} | {c['ours']} | "
                     f"{_mark(c['holds'])} |")
    return "\n".join(lines)


def _set_headings(sets: list[list[str]] | None, abbreviations: dict,
                  set_names: list[str] | None = None) -> tuple[str, str, str, str]:
    """Headings of the redundant-task columns: the summary's three on the domain's first
    redundancy set (preferred task first), and the runs' count over every set (the office,
    one set "pens": "exactly one of AO/SC", "all of AO/SC", "AO and not SC", "pens tasks")."""
    if not sets:                                    # a result written before the field
        return ("exactly one redundant task", "every redundant task",
                "the preferred redundant task only", "redundant tasks")
    names = [abbreviations.get(t, t) for t in sets[0]]
    label = set_names[0] if set_names else "/".join(names)
    count = f"{label} tasks" if len(sets) == 1 else "redundant tasks (every set)"
    return (f"exactly one of {'/'.join(names)}", f"all of {'/'.join(names)}",
            f"{names[0]} and not {'/'.join(names[1:])}", count)


def experiment_markdown(result: dict) -> str:
    out = [f"# Experiment `{result['experiment']}` ({section_label(result['section'])})", "",
           result["description"], "",
           f"Training: method `{result['method']}`, learner {result['learner']}, start "
           f"{result['train_start']}; {result['training'].get('n_runs', 1)} run(s), stopped: "
           f"{result['training'].get('stopped')}.", ""]
    runs = result["training"].get("runs") or []
    abbreviations = result.get("abbreviations") or _OFFICE_ABBREVIATIONS
    headings = _set_headings(result.get("redundant_sets"), abbreviations,
                             result.get("redundant_set_names"))
    if runs:
        count = headings[3]
        out += [f"| training run | time (s) | {count} | sequence | criterion |",
                "|---|---|---|---|---|"]
        for r in runs:
            out.append(f"| {r['run']} | {r['completion_time_s']} | {_count(r)} | "
                       f"{_seq(r, abbreviations)} | "
                       f"{'met' if r['criterion_met'] else ''} |")
        out.append("")
    one, both, preferred, count = headings
    out += ["## Summary per agent", "",
            "| agent | runs | completed | mean completion (s) | 95% CI of the mean (s) "
            "| sd (s) | range (s) "
            f"| {one} | {both} | {preferred} | one of each redundant set "
            "| deliberated transitions | decided by the tie-break |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for agent, s in result["summary"].items():
        ci = s.get("mean_completion_ci95_s")
        ci = f"{ci[0]}-{ci[1]}" if ci else "-"
        rng = s.get("range_completion_s")
        rng = f"{rng[0]}-{rng[1]}" if rng else "-"
        first = (next(iter(s["redundancy"].values())) if s.get("redundancy") else
                 {"exactly_one": s.get("exactly_one_pen", 0), "all": s.get("both_pens", 0),
                  "preferred_only": s.get("ao_not_sc", 0)})
        out.append(f"| {agent} | {s['runs']} | {s['completed']} | {s['mean_completion_s']} | "
                   f"{ci} | {s.get('sd_completion_s') or '-'} | {rng} | {first['exactly_one']} | {first['all']} | {first['preferred_only']} | "
                   f"{s.get('one_of_each_set', '-')} | "
                   f"{s.get('deliberated_transitions', '-')} | "
                   f"{s.get('tie_break_decided', '-')} |")
    out += requests_table(result)
    out += ["", "## Claims", "", claims_table(result["claims"]), ""]
    out += pictures_markdown(result)
    out += ["## Runs", "",
            f"| agent | start | seed | status | time (s) | sequence | {count} |",
            "|---|---|---|---|---|---|---|"]
    for r in result["runs"] + result.get("extra_runs", []):
        out.append(f"| {r['agent']} | {r['start']} | {r.get('seed', 0)} | {r['status']} | "
                   f"{r['completion_time_s']} | {_seq(r, abbreviations)} | {_count(r)} |")
    return "\n".join(out) + "\n"


def requests_table(result: dict) -> list[str]:
    """Requests over time, per agent over its runs: requests, served, mean and worst wait
    (s), contested (none without requests)."""
    summary = {a: s["requests"] for a, s in (result.get("summary") or {}).items()
               if s.get("requests")}
    if not summary:
        return []
    out = ["", "## Requests", "", "Over every test run (wait: arrival to service).", "",
           "| agent | requests | served | mean wait (s) | worst wait (s) | contested |",
           "|---|---|---|---|---|---|"]
    for agent, s in summary.items():
        out.append(f"| {agent} | {s['requests']} | {s['served']} | "
                   f"{s['mean_wait_s'] if s['mean_wait_s'] is not None else '-'} | "
                   f"{s['worst_wait_s'] if s['worst_wait_s'] is not None else '-'} | "
                   f"{s['contested']} |")
    return out


def decided_table(result: dict) -> list[str]:
    """Per agent: deliberated transitions and those the tie-break rule decided."""
    summary = result.get("summary") or {}
    if not summary or not all("tie_break_decided" in s for s in summary.values()):
        return []
    out = ["What decided (over every test run): transitions that deliberated, and those whose "
           "first task the tie-break rule chose (exactly equal utilities).", "",
           "| agent | deliberated transitions | decided by the tie-break |", "|---|---|---|"]
    for agent, s in summary.items():
        out.append(f"| {agent} | {s['deliberated_transitions']} | {s['tie_break_decided']} |")
    return out + [""]


def pictures_markdown(result: dict, heading: str = "## Pictures") -> list[str]:
    """Inline images (links relative to the report's folder) of an experiment's PNGs."""
    pictures = result.get("pictures") or {}
    if not pictures:
        return []
    out = [heading, ""]
    for caption, name in pictures.items():
        out += [f"![{caption}]({name})", "", f"*{caption}* (`{name}`)", ""]
    return out


def reproduce_markdown(results: list[dict], extras: dict) -> str:
    held = [c for r in results for c in r["claims"] if c["holds"] is not None]
    n_ok = sum(c["holds"] for c in held)
    out = ["# Reproduction of Aaron & Admoni (2010), section 5", "",
           f"{n_ok} of {len(held)} thresholded claims hold. Absolute seconds differ from the "
           "paper's (our office is a reconstruction); counts, orderings and ratios are the "
           "targets.", ""]
    for r in results:
        out += [f"## {r['section']} `{r['experiment']}`", "", r["description"], "",
                claims_table(r["claims"]), ""]
        out += decided_table(r)
        out += pictures_markdown(r, f"### Pictures of `{r['experiment']}`")
        out += [f"Details: `{r['experiment']}.md`, `{r['experiment']}.json`.", ""]
    if extras:
        out += ["## Files", ""] + [f"- {k}: `{v}`" for k, v in extras.items()] + [""]
    return "\n".join(out)


def parameter_value(value) -> str:
    """A parameter's value as the tables print it: `g` format, an infinite range (a
    `[team]` communication_range of "always") as "always"."""
    return "always" if value == math.inf else format(value, "g")


def parameters_markdown(parameters) -> str:
    """Reconstructed parameters as the Markdown table `hdca params` prints (one row each:
    name, value, unit, why). `parameters`: anything with those four attributes, such as
    `Domain.all_parameters()` or `hdca_mj.suite.events.documented_parameters()`; the
    documentation's parameters page (docgen/gen_parameters.py) uses it too."""
    lines = ["| parameter | value | unit | why |", "|---|---|---|---|"]
    lines += [f"| `{p.name}` | {parameter_value(p.value)} | {p.unit} | {p.why} |"
              for p in parameters]
    return "\n".join(lines) + "\n"


def splice_section(text: str, name: str, section: str) -> str:
    """`text` with the section `name` (between its begin/end markers) replaced by `section`,
    or appended if it has none; an empty `section` removes it."""
    begin, end = f"<!-- {name}: begin -->", f"<!-- {name}: end -->"
    block = f"{begin}\n{section.rstrip()}\n{end}\n" if section else ""
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        tail = rest.split(end, 1)[1].lstrip("\n")
        return head + block + ("\n" + tail if tail else "")
    return text.rstrip("\n") + "\n\n" + block if block else text


def section_of(text: str, name: str) -> str:
    """The content of section `name` of `text` ('' if none)."""
    begin, end = f"<!-- {name}: begin -->", f"<!-- {name}: end -->"
    if begin in text and end in text:
        return text.split(begin, 1)[1].split(end, 1)[0].strip("\n")
    return ""


RESULTS = "results"


def results_markdown(results: list[dict]) -> str:
    """The README's results table: every claim of every experiment (paper, ours, verdict),
    as `hdca reproduce` writes it to results.md."""
    lines = ["| claim | paper | ours | verdict |", "|---|---|---|---|"]
    for r in results:
        for c in r["claims"]:
            lines.append(f"| {c['section']} {c['claim']} | {c['paper']} | {c['ours']} | "
                         f"{_mark(c['holds'])} |")
    return "\n".join(lines) + "\n"


def _short_sequence(key: str, abbreviations: dict) -> str:
    return _short(key.split(" > "), abbreviations) if key else "(none)"


def cases_markdown(name: str, results: list[dict]) -> str:
    """An experiment with cases (world events; `experiments.with_cases`): per case and
    agent the completion rate, times, interruptions and the sequences, then each case's
    claims."""
    out = [f"# Experiment `{name}`: its cases side by side", "",
           "Per case (its world events), per agent: runs completed, mean completion time "
           "(s, completed runs), the interruptions by world events (all; runs with one; "
           "those followed by a deliberation), the events perceived, and the task "
           "sequences with their counts (how the agent re-sequenced).", "",
           "| case | agent | completed | mean (s) | sd (s) | interruptions | interrupted runs "
           "| deliberated | perceived | sequences |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        for agent, s in r["summary"].items():
            perceived = ", ".join(f"{k} {v}" for k, v in s.get("perceived", {}).items()) or "-"
            seqs = ", ".join(f"{_short_sequence(k, r.get('abbreviations') or _OFFICE_ABBREVIATIONS)} {v}"
                             for k, v in s.get("sequences", {}).items()) or "-"
            out.append(f"| `{r.get('case', r['experiment'])}` | {agent} | "
                       f"{s['completed']}/{s['runs']} | {s['mean_completion_s']} | "
                       f"{s.get('sd_completion_s') or '-'} | {s.get('interruptions', 0)} | "
                       f"{s.get('interrupted_runs', 0)} | "
                       f"{s.get('interruptions_deliberated', 0)} | {perceived} | {seqs} |")
    for r in results:
        events = "; ".join(", ".join(f"{k} {v}" for k, v in e.items())
                           for e in r.get("events", []))
        out += ["", f"## `{r['experiment']}`", "", f"Events: {events or 'none'}.", "",
                claims_table(r["claims"])]
    return "\n".join(out) + "\n"
