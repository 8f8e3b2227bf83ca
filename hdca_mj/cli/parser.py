"""The `hdca` parser: one-line errors, defaults and exit codes in --help, and each
command family's subcommands (`register` of runs, pictures, studies, info)."""
from __future__ import annotations

import argparse


EXIT_CODES = """exit codes:
  0    everything asked for holds (every run completed, every thresholded claim holds)
  1    a run failed or timed out, or a thresholded claim does not hold (the outputs are
       written; the last line, on stderr, says what failed)
  2    bad input (a one-line error naming the field, the file and the valid choices)
  130  interrupted (SIGINT), 143 terminated (SIGTERM): nothing half-written"""


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """--help shows each option's default (unless its help already says it, or there is
    none: None, a flag's False), and the epilog as written."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if (action.option_strings and not any(default is x for x in (None, False, argparse.SUPPRESS))
                and "default" not in text):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """argparse with the project's one-line errors (no usage block); exit code 2; --help
    shows defaults and the exit codes."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Formatter)
        kwargs.setdefault("epilog", EXIT_CODES)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def parser() -> argparse.ArgumentParser:
    import hdca_mj.cli as cli
    from hdca_mj import __version__
    from hdca_mj.cli import info, pictures, runs, studies
    p = _Parser(prog="hdca", description=cli.__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"hdca {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           parser_class=_Parser)
    runs.register(sub)
    pictures.register(sub)
    studies.register(sub, _Parser)
    info.register(sub)
    return p
