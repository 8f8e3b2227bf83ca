"""The parameters page, generated at build time (mkdocs-gen-files) from the data files the
package runs on: every domain file in tasks/ (its reconstructed parameters, the table
`hdca params --domain NAME` prints: `hdca_mj.outputs.report.parameters_markdown` over
`Domain.all_parameters()`), the world events' values in assets/events.toml
(`hdca_mj.suite.events.documented_parameters()`), the noise and the time limits
(assets/noise.toml, assets/time_limit.toml), and each world manifest
(assets/*.world.toml, loaded by `hdca_mj.suite.world.load_world`: its dimensions and targets;
a manifest holds geometry, not {value, unit, why} entries).

Nothing here parses a file: the package's own loaders do, so the page shows what a run uses.
`page()` builds the text (tests/test_docs.py calls it in-process); run by mkdocs the script
writes it to parameters.md; run as `python docgen/gen_parameters.py` it prints it.
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:            # mkdocs runs this file by path, from the repo root
    sys.path.insert(0, str(ROOT))


def domain_files(root: Path = ROOT) -> list[Path]:
    """The domain files the package ships (tasks/*.toml), the office's first."""
    files = sorted((root / "tasks").glob("*.toml"))
    return sorted(files, key=lambda p: p.name != "office_errands.toml")


def world_files(root: Path = ROOT) -> list[Path]:
    """The world manifests the package ships (assets/*.world.toml), the office's first."""
    files = sorted((root / "assets").glob("*.world.toml"))
    return sorted(files, key=lambda p: p.name != "office.world.toml")


def build_commit() -> str:
    """The commit the page is built from, as provenance records it ('abc1234', with
    '+ uncommitted changes' when the checkout is dirty), or 'unknown' outside a checkout."""
    from hdca_mj.harness.provenance import git_state
    state = git_state()
    if not state:
        return "unknown (not a git checkout)"
    commit = state["commit"][:7]
    return commit + (" + uncommitted changes" if state.get("dirty") else "")


def _world_section(path: Path, root: Path) -> list[str]:
    from hdca_mj.suite.world import load_world
    w = load_world(path)
    rel = path.relative_to(root)
    dims = [f"hallway width {w.hallway_width:g} m"]
    if w.block_length is not None:
        dims.append(f"block side {w.block_length:g} m")
    if w.pitch is not None:
        dims.append(f"pitch {w.pitch:g} m")
    out = [f"### `{w.name}` (`{rel}`) {{#world-{w.name}}}", "", w.description, "",
           f"{len(w.intersections)} intersections, {len(w.hallways)} hallway segments; "
           + ", ".join(dims) + f"; showcase start {w.showcase_start}.", "",
           "| target | serves errand | approach point (m) |", "|---|---|---|"]
    for name, errand, xy in zip(w.targets, w.target_errand, w.approach):
        out.append(f"| `{name}` | `{w.errands[errand]}` | ({xy[0]:g}, {xy[1]:g}) |")
    return out + [""]


def page(root: Path = ROOT) -> str:
    """The parameters page's Markdown."""
    from hdca_mj.agent.domain import load_domain
    from hdca_mj.outputs import report
    from hdca_mj.suite import events

    domains = [(p, load_domain(p)) for p in domain_files(root)]
    out = ["# Parameters", "",
           "!!! info \"Generated\"",
           "    Generated when the site is built, by `docgen/gen_parameters.py`, from the data "
           "files of commit "
           f"`{build_commit()}`: each domain's table is what `hdca params --domain NAME` "
           "prints, from the same code. Edit the data files, not this page.", "",
           "Every parameter the paper does not fix is a named entry of a data file, "
           "`{value, unit, why}`: its value, its unit and the reason for the choice "
           "([assumptions](assumptions.md) has the prose, [domain files](formats/domains.md) "
           "the format). Activations are dimensionless, in the paper's range [-10, 10]; "
           "time is in seconds, so a coefficient in a derivative has unit 1/s.", ""]
    for path, domain in domains:
        rel = path.relative_to(root)
        n = len(domain.all_parameters())
        out += [f"## Domain `{domain.name}` (`{rel}`) {{#domain-{path.stem}}}", "",
                f"{n} reconstructed parameters (`hdca params --domain {path.stem}`).", "",
                report.parameters_markdown(domain.all_parameters())]
    rows = events.documented_parameters()
    out += ["## World events (`assets/events.toml`) {#world-events}", "",
            "The world side of world events (`hdca_mj/suite/events.py`, the experiment "
            "`experiments/interruptions.toml`; not in the paper, none in its three "
            f"experiments): {len(rows)} parameters.", "",
            report.parameters_markdown(rows)]
    from hdca_mj.suite import requests
    rows = requests.documented_parameters()
    out += ["## Requests over time (`assets/requests.toml`) {#requests}", "",
            "The world side of requests that arrive during a run (`hdca_mj/suite/requests.py`, "
            "the experiment `experiments/requests.toml`; not in the paper): "
            f"{len(rows)} parameter. The agents' side is each domain's `[requests]`.", "",
            report.parameters_markdown(rows)]
    from hdca_mj import noise
    rows = noise.documented_parameters()
    out += ["## Noise (`assets/noise.toml`) {#noise}", "",
            "The noise of a realization (`hdca_mj/noise.py`; not in the paper): standard "
            "deviations of the target proximity sensors, the perceived pose, the wheel "
            "commands and the start. `[noise]` is what holds by default: all 0, off; "
            "`--realizations N --noise numerical|default` runs the other two levels "
            f"(`hdca_mj/harness/robust.py`): {len(rows)} entries.", "",
            report.parameters_markdown(rows)]
    from hdca_mj.suite import traffic
    rows = traffic.documented_parameters()
    out += ["## Several couriers (`assets/traffic.toml`) {#traffic}", "",
            "The world side of couriers that share the hallways (`hdca_mj/suite/traffic.py`; "
            "not in the paper, whose courier is alone; none acts with one courier): what a "
            "courier senses of the others, where several couriers start, which target serves "
            "whom. The agents' side, their traffic rules, is each domain's `[traffic]` "
            f"section (above): {len(rows)} entries.", "",
            report.parameters_markdown(rows)]
    from hdca_mj import time_limit
    rows = time_limit.documented_parameters()
    out += ["## Time limits from the world (`assets/time_limit.toml`) {#time-limit}", "",
            "`--time-limit auto` (`hdca_mj/time_limit.py`; not in the paper, whose runs end "
            "at a fixed 150 s, still the commands' default): factor x route / speed + "
            "margin, rounded up to a whole second, where route is the sum of the planner's "
            "shortest-path legs from the start through every task's target in the domain's "
            "list order and speed the domain's `navigation.speed`: "
            f"{len(rows)} entries.", "",
            report.parameters_markdown(rows)]
    from hdca_mj.studies.scenarios import spec as scenarios_spec
    rows = scenarios_spec.documented_parameters()
    out += ["## Near-equal priority profiles (`experiments/scenarios/generalize.toml`) "
            "{#scenarios}", "",
            "The priority profiles of `hdca scenarios` (`hdca_mj/studies/scenarios/`; not in "
            "the paper, whose experiments have one profile): each initial intention uniform "
            "within a half width of the mean of the domain file's own, rounded to a "
            f"resolution: {len(rows)} entries.", "",
            report.parameters_markdown(rows),
            "## Worlds (`assets/*.world.toml`) {#worlds}", "",
            "A world manifest is geometry and the errand catalogue in SI units, not "
            "reconstructed parameters; what each world is, from its loaded manifest (the "
            "format: [worlds](formats/worlds.md)):", ""]
    for path in world_files(root):
        out += _world_section(path, root)
    return "\n".join(out).rstrip("\n") + "\n"


def generate() -> None:
    import mkdocs_gen_files
    with mkdocs_gen_files.open("parameters.md", "w") as fd:
        fd.write(page())
    mkdocs_gen_files.set_edit_path("parameters.md", "tasks/office_errands.toml")


if __name__ == "<run_path>":             # mkdocs-gen-files runs scripts with runpy.run_path
    generate()
elif __name__ == "__main__":
    sys.stdout.write(page())
