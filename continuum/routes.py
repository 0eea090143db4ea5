"""Registry of continuum routes: name → ``solve(model, **options) -> SolveResult``.

Routes are imported lazily so a missing optional dependency of one route (e.g. FiPy) never
breaks the others; an unavailable route is reported, not raised.
"""

from __future__ import annotations

import importlib
import time
from typing import Any

from .model import EKTModel
from .result import SolveResult

ROUTES = {
    "algebraic": "continuum.algebraic",
    "bvp": "continuum.bvp",
    "fipy": "continuum.relaxation",
    "mu_i": "continuum.mu_i",
    "ngf": "continuum.ngf",
}

#: Routes that take a baseline parameter set ``params=NAME`` (the local rheologies).
PARAM_ROUTES = ("mu_i", "ngf")


def available() -> list[str]:
    """Names of the routes whose module can be imported here."""
    out = []
    for name, mod in ROUTES.items():
        try:
            importlib.import_module(mod)
        except ImportError:
            continue
        out.append(name)
    return out


#: Routes that are closed forms of the printed laws (no calibrated variant): as a route they
#: refuse calibration factors; as a start of another route (the BVP's and FiPy's algebraic
#: starts) they serve with the printed laws, a start being a guess.
PRINTED_ONLY_ROUTES = ("algebraic",)


def solve(route: str, model: EKTModel, **options: Any) -> SolveResult:
    """Solve ``model`` by ``route``; bad options give an "invalid_input" result, never a raise."""
    if route not in ROUTES:
        raise ValueError(f"route must be one of {sorted(ROUTES)}; got {route!r}")
    t0 = time.perf_counter()
    try:
        mod = importlib.import_module(ROUTES[route])
    except ImportError as exc:
        return SolveResult("invalid_input", f"route {route!r} is not available: {exc}", route, model.to_dict())
    if route in PRINTED_ONLY_ROUTES and model.calibrated:
        return SolveResult("invalid_input", f"the {route} route is the printed laws' closed form and takes no "
                           "calibration factors (k_p, k_s, k_gamma, k_q must be 1); use the bvp or fipy route",
                           route, model.to_dict())
    try:
        return mod.solve(model, **options)
    except ValueError as exc:
        return SolveResult("invalid_input", str(exc), route, model.to_dict(), wall_time_s=time.perf_counter() - t0)
