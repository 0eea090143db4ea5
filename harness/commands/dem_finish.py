"""``harness dem-finish``: ask DEM runs to end their averaging with what they have reached."""

from __future__ import annotations

import argparse
import sys


def register(sub) -> None:
    p = sub.add_parser(
        "dem-finish",
        help="ask DEM runs to end their averaging now, with the standard error they have reached",
        description="Ask each DEM run RUN_DIR (<root>/<engine>/<scenario>/<fidelity>/ of `harness run`) to end its "
        "averaging with what it has reached, e.g. before the machine stops: a running run ends at its next "
        "segment boundary, a stopped one when `harness run` is called again (without running a segment if it "
        "may stop already). Only a flow that passed its steady-state test and averaged the level's minimum time "
        "ends; the level's tolerance and cap are unchanged, and the run's status message and provenance "
        "(finish_request) say that the averaging ended on request, after how long, and with which maximum "
        "relative standard error of the core nu, u, T.",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run directories")
    p.add_argument("--reason", default="", help="recorded with the request (e.g. 'session ends')")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from harness.dem.run import request_finish

    rc = 0
    for d in args.run_dirs:
        try:
            print(request_finish(d, args.reason))
        except ValueError as exc:
            print(f"harness dem-finish: {exc}", file=sys.stderr)
            rc = 2
    return rc
