"""The measured pages, placed at build time (mkdocs-gen-files): each source in
docs/measured/pages/ (committed Markdown with a header; docgen/measured.py) becomes
results/NAME.md (the section 5 results: results/index.md) with a box saying which command
and commit produced it and whether its text is regenerated or carried over. Nothing is run:
the measurements take minutes to hours; docgen/measure.py regenerates sources from the
output folder of a run."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import measured  # noqa: E402  (docgen/measured.py)


def pages() -> dict[str, str]:
    """{site path: Markdown} of every measured page."""
    out = {}
    for src in measured.sources():
        meta, body = measured.read(src)
        out[measured.site_path(src)] = measured.render(
            meta, body, str(src.relative_to(measured.ROOT)))
    return out


def generate() -> None:
    import mkdocs_gen_files
    for path, text in pages().items():
        with mkdocs_gen_files.open(path, "w") as fd:
            fd.write(text)
        src = measured.SOURCES / (Path(path).stem if Path(path).stem != "index" else "results")
        mkdocs_gen_files.set_edit_path(path, str((src.with_suffix(".md")).relative_to(measured.ROOT)))


if __name__ == "<run_path>":             # mkdocs-gen-files runs scripts with runpy.run_path
    generate()
