"""`hdca`: rollouts, training, experiments, reproduction, videos, benchmarks.

Bad input is a one-line error naming the field and the valid choices, with exit code 2; so
is an output that cannot be written (the message names the file). Every file a command
reads is validated before the first run. SIGINT and SIGTERM end a command with one line and
exit code 130 or 143, leaving no temporary file.

Exit codes: 0 when everything asked for holds; 1 when a run failed or timed out or a
thresholded claim does not hold (outputs written, the last line on stderr says what);
2 bad input; 130/143 signals.

The package: `common` (what the commands share: arguments, messages, exit codes), one module
per command family (`runs`: run, train, experiment, reproduce, ablate; `pictures`: video,
view; `studies`: stress, bench, world generate, sweep, scenarios, sensitivity; `info`:
schema, params), each with its commands' options (`register`), `parser` (the parser), and
here `main`: the exit codes, the output locks and the signals.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys

import hdca_mj  # noqa: F401  (sets MUJOCO_GL before anything imports mujoco)
from hdca_mj.cli.common import Terminated, UsageError, say
from hdca_mj.cli.parser import parser

__all__ = ["main", "parser", "UsageError"]


_SIGNALLED: list[int] = []


def _on_signal(signum, frame):
    """SIGINT and SIGTERM end the command with one line (exit 130 / 143), whatever handler
    the command was started with (a shell starts background jobs with SIGINT ignored)."""
    _SIGNALLED.append(signum)
    raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


def _signal_exit(command: str) -> int:
    if _SIGNALLED and _SIGNALLED[0] == signal.SIGINT:
        print(f"hdca {command}: interrupted", file=sys.stderr)
        return 130
    print(f"hdca {command}: terminated", file=sys.stderr)
    return 143


# Options whose value may start with "-" (a point west or south of the origin: --start
# -0.5,10), which argparse would read as an option.
_POINT_OPTIONS = ("--start", "--video-start")
_MUJOCO_GL = ("egl", "osmesa", "glfw", "")


def _join_point_values(argv: list[str]) -> list[str]:
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in _POINT_OPTIONS and i + 1 < len(argv) and argv[i + 1][:1] == "-" and \
                argv[i + 1][1:2].isdigit():
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


# The commands that write an output folder (--out DIR) and those that write an output file.
_FOLDER_OUTPUTS = ("run", "experiment", "reproduce", "ablate", "stress", "bench",
                   "world generate", "sweep", "sensitivity", "scenarios")
_FILE_OUTPUTS = ("train", "video")


def _outputs(args) -> list[tuple[str, bool]]:
    """The outputs a command writes, as (path, is a folder): each is locked while it runs."""
    out = getattr(args, "out", None)
    if not out:
        return []
    if args.command in _FOLDER_OUTPUTS:
        outputs = [(out, True)]
        if args.command == "run" and args.video:
            outputs.append((args.video, False))
        return outputs
    return [(out, False)] if args.command in _FILE_OUTPUTS else []


def main(argv: list[str] | None = None) -> int:
    from hdca_mj.agent.domain import DomainError
    from hdca_mj.util.atomic import OutputError
    argv = _join_point_values(list(sys.argv[1:] if argv is None else argv))
    # GLFW's own warning when no window system answers (MuJoCo's GLFW backend meets it on
    # import): `hdca view` says so in one line instead (adapters.view.check_display).
    import warnings
    warnings.filterwarnings("ignore", message=r"\(\d+\) b'(X11|Wayland)")
    gl = os.environ.get("MUJOCO_GL", "")
    if gl.lower() not in _MUJOCO_GL:
        print(f"hdca: error: MUJOCO_GL={gl}: valid choices are egl, osmesa, glfw (or unset)",
              file=sys.stderr)
        return 2
    try:
        args = parser().parse_args(argv)
    except SystemExit as e:  # --help, or an argparse error already printed
        return 0 if e.code is None else e.code if isinstance(e.code, int) else 2
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    _SIGNALLED.clear()
    try:
        with contextlib.ExitStack() as held:   # one command per output (util.lock)
            from hdca_mj.util import lock
            what = " ".join(["hdca", *argv])[:200]
            for path, folder in _outputs(args):
                held.enter_context(lock.holding(path, folder, what, say))
            code = args.func(args) or 0
    except (UsageError, DomainError, ValueError, OutputError) as e:
        if _SIGNALLED:   # e.g. ffmpeg, in the same process group, died of the signal first
            return _signal_exit(args.command)
        print(f"hdca {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # stdout closed early (`hdca params | head`): not an error of ours
        try:  # so that the interpreter's final flush of stdout does not fail again
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 1
    except OSError as e:  # e.g. --out or --domain names a folder/file of the wrong kind
        where = f"{e.filename}: " if e.filename else ""
        print(f"hdca {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _SIGNALLED.append(signal.SIGINT)
        return _signal_exit(args.command)
    except Terminated:
        _SIGNALLED.append(signal.SIGTERM)
        return _signal_exit(args.command)
    except Exception:
        # The signal's exception raised inside an extension module's import or a library's
        # cleanup comes out as another exception (an ImportError "initialization failed"):
        # a signalled command still ends with its one line.
        if _SIGNALLED:
            return _signal_exit(args.command)
        raise
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return code


if __name__ == "__main__":
    sys.exit(main())
