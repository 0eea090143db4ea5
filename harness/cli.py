"""The ``harness`` command line. Each subcommand lives in ``harness/commands/<name>.py`` and
exposes ``register(subparsers)``; this module only discovers them and turns errors into a
one-line message (set HARNESS_DEBUG=1 to see the traceback instead):

- bad input (ValueError, FileNotFoundError, KeyError): exit code 2;
- an operating-system failure while working (OSError: disk full, permission denied, ...):
  exit code 1, the message names the file when the OS reports one;
- stdout (or stderr) is a pipe whose reader has gone (``harness scenarios | head``): no
  message and no traceback, exit code 141 = 128 + SIGPIPE, what a shell reports for a
  process ended by a closed pipe. This is handled here once, for every subcommand.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import pkgutil
import select
import signal
import sys

from . import __version__, commands

#: Exit code when the output pipe was closed by its reader (128 + SIGPIPE, the shell's value).
EXIT_BROKEN_PIPE = 128 + int(getattr(signal, "SIGPIPE", 13))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="harness",
        description="Validate Extended Kinetic Theory against DEM for steady inclined chute flows. "
        "Units: d = rho_p = g = 1 (lengths in d, velocities in (g d)^1/2, T in g d, stresses in rho_p g d).",
    )
    from pathlib import Path

    from .scenarios import scenario_dirs

    parser.add_argument("--version", action="version", version=(
        f"ekt-harness {__version__} from {Path(__file__).resolve().parent.parent} (scenes: "
        + ", ".join(str(d) for d in scenario_dirs()) + ")"))
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{commands.__name__}.{info.name}")
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        try:
            rc = _main(argv)
        except SystemExit:  # argparse's --help / usage errors: their output may hit the pipe too
            sys.stdout.flush()
            raise
        sys.stdout.flush()  # a closed pipe shows up here, not at interpreter exit
        return rc
    except BrokenPipeError:
        broken = [s for s in (sys.stdout, sys.stderr) if _reader_gone(s)]
        if not broken:  # a pipe to a child process, not our output: an ordinary OS failure
            if os.environ.get("HARNESS_DEBUG"):
                raise
            print(f"harness: error: broken pipe to a child process: {sys.exc_info()[1]}", file=sys.stderr)
            return 1
        _silence(broken)
        return EXIT_BROKEN_PIPE


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        raise
    except (ValueError, FileNotFoundError, KeyError) as exc:
        if os.environ.get("HARNESS_DEBUG"):
            raise
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"harness {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except OSError as exc:
        if os.environ.get("HARNESS_DEBUG"):
            raise
        print(f"harness {args.command}: error: {_os_message(exc, args)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"harness {args.command}: interrupted", file=sys.stderr)
        return 130


#: Errors that can only come from writing: without a file name, the output location is named.
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG}
#: Options through which subcommands name where they write.
_OUTPUT_OPTIONS = ("out", "root", "dest")


def _os_message(exc: OSError, args: argparse.Namespace | None = None) -> str:
    """One line for an OSError: the OS's text and the file it names, or for a write error
    without a file name (a full disk surfaces in write/fsync) the command's output location."""
    text = exc.strerror or str(exc) or type(exc).__name__
    files = [str(f) for f in (exc.filename, exc.filename2) if f is not None]
    if not files and exc.errno in _WRITE_ERRNOS and args is not None:
        files = [f"writing under --{o} {getattr(args, o)}" for o in _OUTPUT_OPTIONS if getattr(args, o, None)]
    return f"{text}: {'; '.join(files)}" if files else text


def _reader_gone(stream) -> bool:
    """True if ``stream`` is a pipe (or socket) whose reading end has been closed."""
    try:
        fd = stream.fileno()
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (AttributeError, OSError, ValueError):
        return False


def _silence(streams) -> None:
    """Point the closed streams at /dev/null so Python's final flush cannot complain."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    for s in streams:
        try:
            os.dup2(devnull, s.fileno())
        except (AttributeError, OSError, ValueError):
            pass
    os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
