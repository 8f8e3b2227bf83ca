"""Regenerates the measured pages' sources (docs/measured/pages/) from an output folder:

    python docgen/measure.py --from OUT_DIR [--from OUT_DIR ...] [--pages results,robust,...]

For each page with a regenerable section (docgen/measured.py's REGENERABLE) whose inputs
are in OUT_DIR, the section between its markers is replaced by what the package writes from
those outputs (the same functions the commands use), and the page's header records the
command and the commit from the outputs' provenance. The prose around a section (what it
shows) is kept as it is: rewrite it by hand if the figures changed its argument. A page
whose inputs are missing is left alone, with one line saying so. With several folders,
each page reads the first folder that has its inputs (the robust page: every folder with a
robust.json).

    results    OUT_DIR/{hebbian,bi,hbi}.json  -> report.results_markdown (= results.md);
                                                 with robust.json folders too, the section
                                                 `robust`: robust.beside_markdown
    robust     OUT_DIR/robust.json (hdca reproduce --realizations N --noise LEVEL)
                                              -> the section `robust-LEVEL`: its robust.md
                                                 without the title, headings one level down
    ablations  OUT_DIR/ablations.md           -> its table and summary (provenance footer
                                                 read for the header)
    atlas      OUT_DIR/atlas.md               -> its text without the title (atlas.json
                                                 has no provenance: the commit is the
                                                 checkout's at regeneration time, said so)
    generalize OUT_DIR/scenarios.json         -> scenarios.md's text without the title
                                                 (hdca scenarios; its headings one level
                                                 down)
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import measured  # noqa: E402


def _commit_of(prov: dict | None) -> str:
    git = (prov or {}).get("git")
    if not git:
        return "not recorded (not run from a git checkout)"
    return f"`{git['commit'][:7]}`" + (" (with uncommitted changes)" if git["dirty"] else "")


def _from_footer(text: str) -> tuple[str | None, str | None]:
    """(command, commit) from a provenance footer (`provenance.markdown_footer`)."""
    m = re.search(r"\*\*Provenance\.\*\* `([^`]*)`; hdca-mujoco \S+, (git ([0-9a-f]+)"
                  r"( \(dirty)?|not from a git checkout)", text)
    if not m:
        return None, None
    commit = (f"`{m.group(3)[:7]}`" + (" (with uncommitted changes)" if m.group(4) else "")
              if m.group(3) else "not recorded (not run from a git checkout)")
    return m.group(1), commit


def _first(outs: list[Path], *names: str) -> Path | None:
    """The first folder of `outs` that has every file `names`."""
    return next((o for o in outs if all((o / n).is_file() for n in names)), None)


def _robust_docs(outs: list[Path]) -> list[tuple[Path, dict]]:
    return [(o, json.loads((o / "robust.json").read_text())) for o in outs
            if (o / "robust.json").is_file()]


def results(outs: list[Path]) -> tuple[dict, str, str] | None:
    from hdca_mj.harness import robust
    from hdca_mj.outputs import report
    names = [f"{n}.json" for n in ("hebbian", "bi", "hbi")]
    out = _first(outs, *names)
    if out is None:
        return None
    docs = [json.loads((out / f).read_text()) for f in names]
    prov = docs[-1].get("provenance")
    sections = {"results": report.results_markdown(docs)}
    levels = _robust_docs(outs)
    if levels:       # every experiment of the run beside its realizations (geography too)
        extra = [json.loads(f.read_text()) for f in [out / "geography.json"] if f.is_file()]
        sections["robust"] = robust.beside_markdown(docs + extra, [d for _, d in levels])
    return sections, (prov or {}).get("command", "hdca reproduce"), _commit_of(prov)


def robust_page(outs: list[Path]) -> tuple[dict, str, str] | None:
    from hdca_mj.harness import robust
    levels = _robust_docs(outs)
    if not levels:
        return None
    sections, commands, commits = {}, [], []
    for out, doc in levels:
        text = robust.robust_markdown(doc)
        text = text.split("\n", 1)[1].lstrip("\n") if text.startswith("# ") else text
        sections[f"robust-{doc['noise']['level']}"] = text.rstrip().replace("\n## ", "\n### ")
        prov = json.loads((out / "hbi.json").read_text()).get("provenance") if (
            out / "hbi.json").is_file() else None
        per = sorted((out / "realizations").glob("r*/hbi.json"))
        if prov is None and per:
            prov = json.loads(per[0].read_text()).get("provenance")
        commands.append((prov or {}).get("command",
                                         f"hdca reproduce --realizations {doc['realizations']}"))
        commits.append(_commit_of(prov))
    return sections, "; ".join(dict.fromkeys(commands)), ", ".join(dict.fromkeys(commits))


def ablations(outs: list[Path]) -> tuple[dict, str, str] | None:
    out = _first(outs, "ablations.md")
    if out is None:
        return None
    f = out / "ablations.md"
    text = f.read_text()
    command, commit = _from_footer(text)
    body = text.split("\n---\n", 1)[0].rstrip()          # without the provenance footer
    return {"ablations": body}, command or "hdca ablate", commit or "not recorded"


def atlas(outs: list[Path]) -> tuple[dict, str, str] | None:
    out = _first(outs, "atlas.md")
    if out is None:
        return None
    f = out / "atlas.md"
    text = f.read_text()
    if text.startswith("# "):
        text = text.split("\n", 1)[1].lstrip("\n")
    command, commit = _from_footer(text)
    text = text.split("\n---\n", 1)[0]                   # without the provenance footer
    if commit is None:                                     # (written before it had one)
        from hdca_mj.harness.provenance import git_state
        commit = (_commit_of({"git": git_state()}) + " (the checkout's when the page was "
                  "regenerated: this atlas.json records no commit)")
    return {"atlas": text.rstrip()}, command or "hdca sensitivity", commit


def generalize(outs: list[Path]) -> tuple[dict, str, str] | None:
    out = _first(outs, "scenarios.json")
    if out is None:
        return None
    f = out / "scenarios.json"
    from hdca_mj.studies.scenarios import scenarios_markdown
    doc = json.loads(f.read_text())
    text = scenarios_markdown(doc)
    text = text.split("\n", 1)[1].lstrip("\n") if text.startswith("# ") else text
    prov = doc.get("provenance")
    return ({"generalize": text.rstrip().replace("\n## ", "\n### ")},
            (prov or {}).get("command", "hdca scenarios"), _commit_of(prov))


BUILDERS = {"results": results, "robust": robust_page, "ablations": ablations,
            "atlas": atlas, "generalize": generalize}


def regenerate(outs: Path | list[Path], names: list[str], folder: Path = measured.SOURCES,
               say=print) -> list[str]:
    """Regenerates the named pages' sections from the folders `outs`; returns the pages
    changed."""
    from hdca_mj.outputs import report
    outs = [outs] if isinstance(outs, Path) else list(outs)
    where = ", ".join(map(str, outs))
    changed = []
    for name in names:
        built = BUILDERS[name](outs)
        src = folder / f"{name}.md"
        if built is None:
            say(f"{name}: inputs not in {where} "
                f"({'; '.join(measured.REGENERABLE[name].values())}); left as is")
            continue
        sections, command, commit = built
        meta, body = measured.read(src)
        for section, text in sections.items():
            if f"<!-- {section}: begin -->" not in body:
                raise SystemExit(f"{src}: no <!-- {section}: begin --> marker")
            body = report.splice_section(body, section, text)
        meta.update(command=command, commit=commit,
                    measured=f"Regenerated from the outputs in "
                             f"{', '.join(f'`{o.name}/`' for o in outs)} by "
                             "`docgen/measure.py`.",
                    source=f"section{'s' if len(sections) > 1 else ''} "
                           f"{', '.join(f'`{k}`' for k in sections)} generated by "
                           "docgen/measure.py",
                    generated_sections=", ".join(f"`{k}`" for k in sections))
        measured.write(src, meta, body)
        changed.append(name)
        say(f"{name}: sections {', '.join(sections)} regenerated from {where} ({command}, "
            f"commit {commit})")
    return changed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--from", dest="out", required=True, type=Path, action="append",
                    help="an output folder of hdca reproduce / ablate / sensitivity / "
                         "scenarios (repeat it: each page reads the first with its inputs)")
    ap.add_argument("--pages", default=",".join(BUILDERS),
                    help=f"comma-separated, of {', '.join(BUILDERS)} (default: all)")
    args = ap.parse_args(argv)
    names = [n for n in args.pages.split(",") if n]
    bad = [n for n in names if n not in BUILDERS]
    not_dirs = [o for o in args.out if not o.is_dir()]
    if bad or not_dirs:
        ap.error(f"--pages: {', '.join(bad)}: valid choices are {', '.join(BUILDERS)}" if bad
                 else f"--from {not_dirs[0]}: not a folder")
    regenerate(args.out, names)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
