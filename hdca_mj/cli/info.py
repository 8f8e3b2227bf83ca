"""The commands that describe: schema (the outputs' JSON Schemas), params (every
reconstructed parameter)."""
from __future__ import annotations

from pathlib import Path

from hdca_mj.cli.common import UsageError, domain_of, say


def cmd_params(args) -> None:
    from hdca_mj.outputs import report
    say(report.parameters_markdown(domain_of(args).all_parameters()).rstrip("\n"))


def cmd_schema(args) -> int:
    """The published outputs' JSON Schemas (`hdca_mj.outputs.schemas`): one printed, all
    written to a folder, or files checked against one."""
    import json
    from hdca_mj.outputs import schemas
    from hdca_mj.util.atomic import json_text, write_text_atomic
    if args.validate:
        if args.kind is None:
            raise UsageError("--validate: name the kind of the files; valid choices are "
                             + ", ".join(schemas.MODELS))
        for path in args.validate:
            try:
                data = json.loads(Path(path).read_text())
            except (OSError, ValueError) as e:
                raise UsageError(f"{path}: not a readable JSON file ({e})") from None
            schemas.check(args.kind, data, str(path))
            say(f"{path}: a valid {args.kind} output ({schemas.model_for(args.kind).__name__})")
        return 0
    if args.out:
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise UsageError(f"--out {args.out!r}: is a file; valid choices are a new or an "
                             "existing folder")
        out.mkdir(parents=True, exist_ok=True)
        kinds = [args.kind] if args.kind else list(schemas.MODELS)
        written = []
        for kind in kinds:
            path = out / f"{kind}.schema.json"
            write_text_atomic(path, json_text(schemas.json_schema(kind), path))
            written.append(str(path))
        say("wrote " + ", ".join(written))
        return 0
    if args.kind is None:
        for kind, model in schemas.MODELS.items():
            say(f"{kind:13s}{model.what}: {schemas.FILES[kind]}")
        return 0
    say(json_text(schemas.json_schema(args.kind)).rstrip("\n"))
    return 0



def register(sub) -> None:
    from hdca_mj.outputs.schemas import MODELS
    sp = sub.add_parser("schema", help="the JSON Schemas of the outputs (run records, "
                        "experiment results, coefficients, robust.json); check files")
    sp.add_argument("kind", nargs="?", choices=list(MODELS), default=None,
                    help="the output: " + ", ".join(MODELS) + " (default: list them)")
    sp.add_argument("--out", default=None, metavar="DIR",
                    help="write KIND.schema.json (every kind without KIND) into DIR")
    sp.add_argument("--validate", nargs="+", default=None, metavar="FILE",
                    help="check FILEs against KIND's model (exit 2 at the first that fails)")
    sp.set_defaults(func=cmd_schema)

    sp = sub.add_parser("params", help="every reconstructed parameter as a Markdown table")
    sp.add_argument("--domain", default=None,
                    help="domain: a name in tasks/ or a .toml file (default: office_errands)")
    sp.set_defaults(func=cmd_params)
