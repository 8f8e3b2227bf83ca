"""The API reference, generated at build time (mkdocs-gen-files + mkdocs-literate-nav): one
page per public module of the package, found by walking `hdca_mj/` (whatever its layout),
so that no page list has to follow the package's modules. Private modules (a leading
underscore anywhere in the dotted name) are skipped.

The package's top-level names are loaded lazily (`hdca_mj.__getattr__` over `hdca_mj._LAZY`),
which static analysis cannot follow: its page documents each of them explicitly, from
`_LAZY` as the package declares it.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "hdca_mj"


def public_modules(root: Path = ROOT, package: str = PACKAGE) -> list[tuple[str, ...]]:
    """The dotted names (as tuples) of every public module and package under `package`:
    every .py file of a folder that is a package (has an __init__.py, as have all its
    parents), none of whose name parts starts with an underscore (`__init__` stands for its
    package)."""
    out = []
    for path in sorted((root / package).rglob("*.py")):
        rel = path.relative_to(root).with_suffix("")
        parts = rel.parts
        if not all((root.joinpath(*parts[:i]) / "__init__.py").is_file()
                   for i in range(1, len(parts))):
            continue                     # a folder that is not a package (data, scripts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts[-1] == "__main__" or any(p.startswith("_") for p in parts):
            continue
        out.append(parts)
    return out


def lazy_names(root: Path = ROOT, package: str = PACKAGE) -> dict[str, tuple[str, str | None]]:
    """`_LAZY` of the package's __init__: {public name: (module, attribute or None)}, read
    without importing the package."""
    tree = ast.parse((root / package / "__init__.py").read_text())
    for node in tree.body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id == "_LAZY" for t in targets):
            return {k: tuple(v) for k, v in ast.literal_eval(node.value).items()}
    return {}


def page_path(parts: tuple[str, ...]) -> str:
    """The reference page of a module, relative to reference/: a package's is its
    folder's index.md."""
    if len(parts) == 1 or (ROOT.joinpath(*parts) / "__init__.py").is_file():
        return "/".join(parts) + "/index.md"
    return "/".join(parts) + ".md"


def top_level_page(modules: list[tuple[str, ...]], root: Path = ROOT,
                   package: str = PACKAGE) -> str:
    """The package's own page: its docstring, then each lazily loaded public name."""
    lazy = lazy_names(root, package)
    dotted = {".".join(p): p for p in modules}
    here = page_path((package,))
    out = [f"# `{package}`", "", f"::: {package}", "    options:", "      members: false",
           "      show_root_heading: false", "", "## Public names", "",
           f"`import {package}` stays cheap: these names are loaded on first use (the "
           f"package's `__getattr__`).", "",
           "| name | is |", "|---|---|"]
    for name, (module, attr) in lazy.items():
        target = f"{module}.{attr}" if attr else module
        if attr is None and module in dotted:
            link = _relative(here, page_path(dotted[module]))
            out.append(f"| `{package}.{name}` | the module [`{module}`]({link}) |")
        else:
            out.append(f"| [`{package}.{name}`](#{target}) | `{target}` |")
    for name, (module, attr) in lazy.items():
        if attr is None:
            continue
        # Members stay on the defining module's page (one URL per object for autorefs).
        out += ["", f"::: {module}.{attr}", "    options:", "      members: false",
                f"      heading: \"{package}.{name}\"", "      heading_level: 3",
                f"      toc_label: \"{package}.{name}\""]
    return "\n".join(out) + "\n"


def _relative(frm: str, to: str) -> str:
    """The link from page `frm` to page `to` (both relative to reference/)."""
    a, b = frm.split("/")[:-1], to.split("/")
    i = 0
    while i < len(a) and i < len(b) - 1 and a[i] == b[i]:
        i += 1
    return "/".join([".."] * (len(a) - i) + b[i:])


def generate() -> None:
    import mkdocs_gen_files

    modules = public_modules()
    nav = mkdocs_gen_files.Nav()
    for parts in modules:
        doc = page_path(parts)
        nav[parts] = doc
        with mkdocs_gen_files.open(f"reference/{doc}", "w") as fd:
            if parts == (PACKAGE,):
                fd.write(top_level_page(modules))
            else:
                fd.write(f"::: {'.'.join(parts)}\n")
        source = ROOT.joinpath(*parts)
        source = source / "__init__.py" if source.is_dir() else source.with_suffix(".py")
        mkdocs_gen_files.set_edit_path(f"reference/{doc}", source.relative_to(ROOT))
    with mkdocs_gen_files.open("reference/SUMMARY.md", "w") as fd:
        fd.writelines(nav.build_literate_nav())


generate()
