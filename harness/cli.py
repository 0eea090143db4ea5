"""The ``harness`` command line. Each subcommand lives in ``harness/commands/<name>.py`` and
exposes ``register(subparsers)``; this module only discovers them and turns errors into a
one-line message with exit code 2 (set HARNESS_DEBUG=1 to see the traceback instead).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

from . import __version__, commands


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="harness",
        description="Validate Extended Kinetic Theory against DEM for steady inclined chute flows. "
        "Units: d = rho_p = g = 1 (lengths in d, velocities in (g d)^1/2, T in g d, stresses in rho_p g d).",
    )
    parser.add_argument("--version", action="version", version=f"ekt-harness {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{commands.__name__}.{info.name}")
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        if os.environ.get("HARNESS_DEBUG"):
            raise
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"harness {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"harness {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
