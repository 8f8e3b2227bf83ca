"""Regenerates the measured pages' sources (docs/measured/pages/) from an output folder:

    python docgen/measure.py --from OUT_DIR [--pages results,ablations,atlas]

For each page with a regenerable section (docgen/measured.py's REGENERABLE) whose inputs
are in OUT_DIR, the section between its markers is replaced by what the package writes from
those outputs (the same functions the commands use), and the page's header records the
command and the commit from the outputs' provenance. The prose around a section (what it
shows) is kept as it is: rewrite it by hand if the figures changed its argument. A page
whose inputs are missing is left alone, with one line saying so.

    results    OUT_DIR/{hebbian,bi,hbi}.json  -> report.results_markdown (= results.md)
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


def results(out: Path) -> tuple[str, str, str] | None:
    from hdca_mj.outputs import report
    files = [out / f"{n}.json" for n in ("hebbian", "bi", "hbi")]
    if not all(f.is_file() for f in files):
        return None
    docs = [json.loads(f.read_text()) for f in files]
    prov = docs[-1].get("provenance")
    return (report.results_markdown(docs), (prov or {}).get("command", "hdca reproduce"),
            _commit_of(prov))


def ablations(out: Path) -> tuple[str, str, str] | None:
    f = out / "ablations.md"
    if not f.is_file():
        return None
    text = f.read_text()
    command, commit = _from_footer(text)
    body = text.split("\n---\n", 1)[0].rstrip()          # without the provenance footer
    return body, command or "hdca ablate", commit or "not recorded"


def atlas(out: Path) -> tuple[str, str, str] | None:
    f = out / "atlas.md"
    if not f.is_file():
        return None
    text = f.read_text()
    if text.startswith("# "):
        text = text.split("\n", 1)[1].lstrip("\n")
    from hdca_mj.harness.provenance import git_state
    return (text.rstrip(), "hdca sensitivity",
            _commit_of({"git": git_state()}) + " (the checkout's when the page was "
            "regenerated: atlas.json records no commit)")


def generalize(out: Path) -> tuple[str, str, str] | None:
    f = out / "scenarios.json"
    if not f.is_file():
        return None
    from hdca_mj.studies.scenarios import scenarios_markdown
    doc = json.loads(f.read_text())
    text = scenarios_markdown(doc)
    text = text.split("\n", 1)[1].lstrip("\n") if text.startswith("# ") else text
    prov = doc.get("provenance")
    return (text.rstrip().replace("\n## ", "\n### "),
            (prov or {}).get("command", "hdca scenarios"), _commit_of(prov))


BUILDERS = {"results": results, "ablations": ablations, "atlas": atlas,
            "generalize": generalize}


def regenerate(out: Path, names: list[str], folder: Path = measured.SOURCES,
               say=print) -> list[str]:
    """Regenerates the named pages' sections from `out`; returns the pages changed."""
    from hdca_mj.outputs import report
    changed = []
    for name in names:
        built = BUILDERS[name](out)
        src = folder / f"{name}.md"
        if built is None:
            say(f"{name}: inputs not in {out} ({measured.REGENERABLE[name][name]}); left as is")
            continue
        section, command, commit = built
        meta, body = measured.read(src)
        if f"<!-- {name}: begin -->" not in body:
            raise SystemExit(f"{src}: no <!-- {name}: begin --> marker")
        body = report.splice_section(body, name, section)
        meta.update(command=command, commit=commit,
                    measured=f"Regenerated from the outputs in `{out.name}/` by "
                             "`docgen/measure.py`.",
                    source=f"section `{name}` generated by docgen/measure.py",
                    generated_sections=f"`{name}`")
        measured.write(src, meta, body)
        changed.append(name)
        say(f"{name}: section regenerated from {out} ({command}, commit {commit})")
    return changed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--from", dest="out", required=True, type=Path,
                    help="an output folder of hdca reproduce / ablate / sensitivity")
    ap.add_argument("--pages", default=",".join(BUILDERS),
                    help=f"comma-separated, of {', '.join(BUILDERS)} (default: all)")
    args = ap.parse_args(argv)
    names = [n for n in args.pages.split(",") if n]
    bad = [n for n in names if n not in BUILDERS]
    if bad or not args.out.is_dir():
        ap.error(f"--pages: {', '.join(bad)}: valid choices are {', '.join(BUILDERS)}" if bad
                 else f"--from {args.out}: not a folder")
    regenerate(args.out, names)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
