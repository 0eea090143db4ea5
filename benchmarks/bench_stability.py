"""Numerical stability of the continuum routes at scale: hard cases, counted.

Units d = ρ_p = g = 1 throughout (the model fields of `continuum.model.EKTModel`).

For every continuum route (``continuum.routes.ROUTES``: algebraic, bvp, fipy, and mu_i / ngf
when present) this draws N reproducible parameter sets — case ``i`` of a route always comes
from ``numpy.random.default_rng([seed, route_index, i])`` — covering e_n, θ, μ, hold-up,
sidewalls, every model variant and closure, solver tolerances and grid sizes, with deliberate
hard regions (ν → ν_c at low θ and low ν_c, angles with no steady state, thin dilute layers).
Each case gets a small WORK budget (nodes, cells, simulated time or steps) and runs through
the public entry point ``continuum.routes.solve`` in a worker process (a pool of one); the
parent waits at most ``--hang-guard`` seconds per case, then kills and restarts the worker,
so a hang is counted, not suffered.

What is counted per route: outcomes by status and reason, NaN/inf in "ok" profiles (must be
0), tracebacks = exceptions escaping ``solve`` (must be 0), hangs (must be 0), worker deaths,
"invalid_input" on inputs the model accepted, and max / median wall time.

Results (``--out``, default benchmarks/results/):
- ``stability_cases_<route>.jsonl`` — one line per case, appended as it finishes (resumable:
  a rerun skips cases already done with the same route code; cases of changed code are redone;
  routes may run in separate processes side by side);
- ``stability.json`` — the per-route summary with reproducers of every defect;
- ``stability.csv`` — route, status, reason, count; ``stability.png`` — the same as bars.

Run: ``nice -n 10 .venv/bin/python benchmarks/bench_stability.py --n 1000`` (``--routes
bvp,fipy`` to restrict, ``--fresh`` to start over, ``--summary-only`` to rewrite the summary
from the case files, ``--recheck`` to rerun every defect found so far, of any code version, on
today's code -> ``stability_recheck.json``). The small version is tests/test_stability_small.py.

Budgets: most cases get a tiny budget (a few steps or continuation solves: robustness of the
start, where NaN and exceptions appear first), a quarter a moderate one (reaching verdicts).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import hashlib
import json
import math
import multiprocessing as mp
import os
import statistics
import sys
import time
import traceback
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from continuum import routes  # noqa: E402
from continuum.model import M_PERIODIC, M_SIDEWALLS, EKTModel  # noqa: E402
from continuum.result import PROFILE_COLUMNS, STATUSES, SolveResult  # noqa: E402
from validation.baseline_fit import load_sets  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
#: Order fixes each route's random stream (a new route never changes the others' cases).
ROUTE_ORDER = ("algebraic", "bvp", "fipy", "mu_i", "ngf")
#: the committed parameter sets of the baseline routes (what `harness validate` passes them)
PARAM_SETS = load_sets()


# ---------------------------------------------------------------------- sampling
def _logu(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _logint(rng: np.random.Generator, lo: int, hi: int) -> int:
    return int(round(_logu(rng, lo, hi)))


def model_fields() -> set[str]:
    return {f.name for f in dataclasses.fields(EKTModel)}


def top_closures() -> list[str]:
    """Names of the top closures `continuum.boundary` publishes (empty before they exist)."""
    try:
        from continuum import boundary
    except ImportError:
        return []
    return sorted(getattr(boundary, "TOP_CLOSURES", {}) or {})


def sample_model(rng: np.random.Generator) -> tuple[str, dict[str, Any]]:
    """A regime name and an EKTModel keyword dict (it may still be rejected by the model)."""
    regime = str(rng.choice(["paper", "wide", "near_nu_c", "steep", "thin_dilute", "shallow"],
                            p=[0.25, 0.25, 0.15, 0.12, 0.13, 0.10]))
    m: dict[str, Any] = {}
    if regime == "paper":
        m["en"] = float(rng.choice([0.5, 0.6, 0.7]))
        m["theta_deg"] = float(rng.uniform(20.0, 32.0))
    else:
        m["en"] = 1.0 if rng.random() < 0.05 else float(rng.uniform(0.05, 1.0))
        lo, hi = {"wide": (1.0, 60.0), "near_nu_c": (5.0, 22.0), "steep": (30.0, 80.0),
                  "thin_dilute": (15.0, 45.0), "shallow": (0.5, 15.0)}[regime]
        m["theta_deg"] = float(rng.uniform(lo, hi))
    m["mu"] = float(rng.choice([0.0, 0.1, 0.45, 0.45, float(rng.uniform(0.0, 2.0))]))
    if regime == "near_nu_c":
        m["nu_c"] = float(rng.uniform(0.401, 0.66))
    elif rng.random() < 0.15:
        m["nu_c"] = float(rng.uniform(0.5, 0.65))
    sidewalls = bool(rng.random() < 0.3)
    if sidewalls:
        m["sidewalls"] = True
        m["mu_w"] = float(rng.uniform(0.0, 0.8))
        m["l_y"] = _logu(rng, 3.0, 300.0)
    if regime == "thin_dilute":
        m["holdup"] = _logu(rng, 0.05, 1.5)
    elif regime == "paper":
        m["holdup"] = M_SIDEWALLS if sidewalls else M_PERIODIC
    else:
        m["holdup"] = _logu(rng, 0.3, 120.0)
    if rng.random() < 0.15:
        m["correlation"] = False
    if rng.random() < 0.2:
        nu_c = m.get("nu_c", 0.59)
        m["nu_f"] = float(rng.uniform(nu_c, min(0.75, 0.999)))
    if rng.random() < 0.2:
        m["richman_P"] = "rederived"
    if rng.random() < 0.15:
        m["L_floor"] = _logu(rng, 0.02, 3.0)
    if rng.random() < 0.15:
        m["top_scale"] = _logu(rng, 0.1, 30.0)
    if rng.random() < 0.2:
        m["top_shear_scale"] = _logu(rng, 0.3, 30.0)
    if rng.random() < 0.1:
        m["top_nuT"] = _logu(rng, 0.003, 0.5)
    if rng.random() < 0.15:
        m["base"] = "measured"
        m["u_b_measured"] = float(rng.uniform(0.0, 8.0))
        m["Q_b_measured"] = float(rng.uniform(-3.0, 3.0))
    if rng.random() < 0.2:
        m["edge_gap"] = float(rng.uniform(0.0, 0.732))
    if rng.random() < 0.1:
        m["z_b"] = float(rng.uniform(0.0, 3.0))
    closures = top_closures()
    if closures and "top" in model_fields():
        top = str(rng.choice(closures))
        m["top"] = top
        if top == "measured":
            m["top_measured"] = _sample_top_measured(rng, m)
    return regime, {k: v for k, v in m.items() if k in model_fields()}


def _sample_top_measured(rng: np.random.Generator, m: dict[str, Any]) -> dict[str, float]:
    """Plausible DEM top values (z_t, nu_t, T_t, p_t, s_t = p_t tan θ, Q_t) for the measured closure."""
    nu_t = float(rng.uniform(0.02, 0.45))
    T_t = _logu(rng, 0.01, 3.0)
    p_t = nu_t * T_t * float(rng.uniform(1.0, 3.0))
    tan = math.tan(math.radians(m["theta_deg"]))
    return {"z_t": float(m.get("z_b", 1.5) + m["holdup"] / max(nu_t, 0.3)), "nu_t": nu_t, "T_t": T_t,
            "p_t": p_t, "s_t": p_t * tan, "Q_t": -p_t * math.sqrt(T_t) * tan ** 2}


def route_parameters(route: str) -> set[str]:
    """Keyword options the route's ``solve`` names (FiPy's ``**options`` go to ``relax``)."""
    import importlib
    import inspect

    mod = importlib.import_module(routes.ROUTES[route])
    fns = [mod.solve] + ([mod.relax] if route == "fipy" and hasattr(mod, "relax") else [])
    names = {n for f in fns for n, p in inspect.signature(f).parameters.items()
             if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)}
    return names - {"model"}


def _module_constant(route: str, name: str, default: tuple) -> tuple:
    import importlib

    return tuple(getattr(importlib.import_module(routes.ROUTES[route]), name, default))


def sample_options(route: str, rng: np.random.Generator, accepted: set[str], small: bool = False) -> dict[str, Any]:
    """Solver options with a small WORK budget (``small``: the test-suite size). Wall-clock
    limits are passed only as wide hang guards; the budgets are evaluations, steps, nodes."""
    o: dict[str, Any] = {}
    if route == "algebraic":
        o["inversion"] = str(rng.choice(["dense", "full"]))
        o["n_points"] = int(rng.choice([3, 4, _logint(rng, 5, 5000)]))
    elif route == "bvp":
        moderate = not small and rng.random() < 0.15
        o["tol"] = _logu(rng, 1e-8, 1e-2) if not small else _logu(rng, 1e-5, 1e-2)
        o["max_nodes"] = _logint(rng, 50, 4000 if moderate else (300 if small else 600))
        o["continuation"] = bool(rng.random() < 0.85)
        o["max_rhs_evals"] = _logint(rng, 2000, 15000) if moderate else _logint(rng, 100, 400 if small else 1000)
        o["max_steps"] = _logint(rng, 4, 40) if moderate else _logint(rng, 1, 2 if small else 3)
        starts = _module_constant(route, "STARTS", ())
        if starts and rng.random() < 0.4:
            k = int(rng.integers(1, len(starts) + 1))
            o["starts"] = tuple(str(x) for x in rng.choice(starts, size=k, replace=False))
        o["time_limit_s"] = 120.0  # a wide hang guard, not the budget
    elif route == "fipy":
        moderate = not small and rng.random() < 0.15
        o["cells"] = _logint(rng, 4, 60 if moderate else (8 if small else 16))
        o["tol"] = _logu(rng, 1e-6, 1e-2)
        o["t_max"] = _logu(rng, 0.5, 2000.0 if moderate else 50.0)
        o["max_steps"] = _logint(rng, 5, 80) if moderate else _logint(rng, 1, 3 if small else 4)
        o["max_sweeps"] = _logint(rng, 2, 30)
        if rng.random() < 0.2:
            o["anderson"] = int(rng.integers(0, 6))
        if rng.random() < 0.2:
            o["gauss_seidel"] = bool(rng.random() < 0.5)
        if rng.random() < 0.15:
            o["compression"] = False
        o["time_limit_s"] = 120.0  # a wide hang guard, not the budget
    elif route == "mu_i":
        o["params"] = str(rng.choice(["fit", "jop2006"]))
        o["n"] = int(rng.choice([3, 4, _logint(rng, 5, 300 if small else 4000)]))
        if rng.random() < 0.3:
            o["base_slip"] = float(rng.uniform(0.0, 5.0))
    elif route == "ngf":
        o["params"] = str(rng.choice(["fit", "jop2006"]))
        o["n"] = _logint(rng, 4, 60 if small else 800)
        o["form"] = str(rng.choice(_module_constant(route, "FORMS", ("kh2015",))))
        o["dilatancy"] = str(rng.choice(_module_constant(route, "DILATANCY", ("local",))))
        o["max_newton"] = _logint(rng, 1, 20 if small else 100)
        o["max_outer"] = _logint(rng, 1, 20 if small else 300)
        o["tol"] = _logu(rng, 1e-12, 1e-4)
        if rng.random() < 0.3:
            o["A"] = _logu(rng, 1e-3, 3.0)
        if rng.random() < 0.3:
            o["base_bc"] = str(rng.choice(_module_constant(route, "BASE_BCS", ("zero",))))
            if o["base_bc"] == "wall":
                o["g_wall"] = _logu(rng, 1e-3, 10.0)
        if rng.random() < 0.2:
            o["base_slip"] = float(rng.uniform(0.0, 5.0))
    return {k: v for k, v in o.items() if k in accepted}


def make_case(route: str, index: int, seed: int, small: bool = False) -> dict[str, Any]:
    """Case ``index`` of ``route`` (the same dict every time for the same seed and code)."""
    rng = np.random.default_rng([seed, ROUTE_ORDER.index(route) if route in ROUTE_ORDER else 99, index])
    regime, model = sample_model(rng)
    return {"route": route, "index": index, "seed": seed, "regime": regime, "model": model,
            "options": sample_options(route, rng, route_parameters(route), small)}


# ---------------------------------------------------------------------- one case (in the worker)
def run_case(case: dict[str, Any]) -> dict[str, Any]:
    """Solve one case; every exception escaping ``routes.solve`` is caught and recorded."""
    out: dict[str, Any] = {"outcome": "result"}
    try:
        model = EKTModel(**case["model"])
    except ValueError as exc:
        return {"outcome": "model_rejected", "status": None, "reason": "model_rejected", "message": str(exc)[:300]}
    except Exception as exc:  # a model that raises something else is itself a defect
        return _traceback_row("EKTModel", exc)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            opts = dict(case["options"])
            if case["route"] in routes.PARAM_ROUTES:  # named sets are looked up in the committed file
                opts["param_sets"] = PARAM_SETS
            res = routes.solve(case["route"], model, **opts)
        except Exception as exc:
            row = _traceback_row("routes.solve", exc)
            row["wall"] = time.perf_counter() - t0
            return row
    out["wall"] = time.perf_counter() - t0
    out["warnings"] = len(caught)
    if caught:
        w = caught[0]
        out["first_warning"] = f"{w.category.__name__}: {w.message} ({Path(w.filename).name}:{w.lineno})"[:200]
    if not isinstance(res, SolveResult) or res.status not in STATUSES:
        return {**out, "outcome": "unclassified", "status": str(getattr(res, "status", None)), "reason": "unclassified",
                "message": repr(res)[:300]}
    out["status"] = res.status
    out["reason"] = reason_of(res)
    out["message"] = (res.message or "")[:300]
    out["nonfinite_ok"] = nonfinite_in_ok(res)
    out["implausible_ok"] = implausible_ok(res) if res.ok else None
    try:
        json.dumps(res.summary(), allow_nan=False)
        out["summary_ok"] = True
    except (TypeError, ValueError) as exc:
        out["summary_ok"] = False
        out["summary_error"] = f"{type(exc).__name__}: {exc}"[:200]
    if res.ok:
        pr = res.profile
        out["h"] = float(pr["z"][-1])
        out["nu_max"] = float(np.max(pr["nu"]))
        out["n_profile"] = int(len(pr["z"]))
    return out


def _traceback_row(where: str, exc: BaseException) -> dict[str, Any]:
    tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
    return {"outcome": "traceback", "status": None, "reason": f"{where}: {type(exc).__name__}",
            "message": f"{type(exc).__name__}: {exc}"[:300], "traceback": "".join(tb[-6:])[-2500:]}


def reason_of(res: SolveResult) -> str:
    """A machine-readable reason: ``extra['reason']`` or ``extra['verdict']`` if it is a label."""
    if res.ok:
        return "-"
    for key in ("reason", "verdict"):
        v = res.extra.get(key)
        if isinstance(v, str) and v and len(v) <= 40 and all(ch.isalnum() or ch in "_-" for ch in v):
            return v
    return "unlabelled"


def nonfinite_in_ok(res: SolveResult) -> int:
    """Number of NaN/inf values in an "ok" profile (0 for other statuses)."""
    if not res.ok:
        return 0
    return int(sum(np.size(v) - np.count_nonzero(np.isfinite(np.asarray(v, dtype=float)))
                   for k, v in res.profile.items() if k in PROFILE_COLUMNS))


def implausible_ok(res: SolveResult) -> list[str]:
    """Physical sanity of an ok profile: z increasing, 0 <= ν < 1, T >= 0, p >= 0 (to 1e-9)."""
    pr = {k: np.asarray(v, dtype=float) for k, v in res.profile.items()}
    bad = []
    if len(pr["z"]) > 1 and not np.all(np.diff(pr["z"]) > 0):
        bad.append("z not increasing")
    if not (np.all(pr["nu"] >= -1e-9) and np.all(pr["nu"] < 1.0)):
        bad.append(f"nu outside [0, 1): [{pr['nu'].min():.3g}, {pr['nu'].max():.3g}]")
    if not np.all(pr["T"] >= -1e-9):
        bad.append(f"T < 0: min {pr['T'].min():.3g}")
    if not np.all(pr["p"] >= -1e-9):
        bad.append(f"p < 0: min {pr['p'].min():.3g}")
    return bad


# ---------------------------------------------------------------------- the pool of one
def _worker(conn, func) -> None:
    while True:
        try:
            case = conn.recv()
        except EOFError:
            return
        if case is None:
            return
        conn.send(func(case))


class Pool1:
    """One worker process; a case that overruns the hang guard kills it (and is a "hang")."""

    def __init__(self, hang_guard_s: float, func=None) -> None:
        self.hang_guard_s = hang_guard_s
        self.func = func or run_case
        self.ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        self.proc = None
        self.conn = None

    def _start(self) -> None:
        parent, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=_worker, args=(child, self.func), daemon=True)
        self.proc.start()
        child.close()
        self.conn = parent

    def run(self, case: dict[str, Any]) -> dict[str, Any]:
        if self.proc is None or not self.proc.is_alive():
            self._start()
        t0 = time.perf_counter()
        self.conn.send(case)
        if self.conn.poll(self.hang_guard_s):
            try:
                row = self.conn.recv()
            except EOFError:
                row = None
            if row is not None:
                return row
            proc = self.proc
            self._stop()
            return {"outcome": "worker_died", "status": None, "reason": "worker_died",
                    "message": f"worker exited with code {proc.exitcode}", "wall": time.perf_counter() - t0}
        self._stop()
        return {"outcome": "hang", "status": None, "reason": "hang",
                "message": f"no result within the hang guard of {self.hang_guard_s:g} s", "wall": time.perf_counter() - t0}

    def _stop(self) -> None:
        if self.proc is not None and self.proc.is_alive():
            self.proc.kill()
        if self.proc is not None:
            self.proc.join(5)
        self.proc = None

    def close(self) -> None:
        if self.proc is not None and self.proc.is_alive():
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            self.proc.join(5)
        self._stop()


# ---------------------------------------------------------------------- code identity
def route_code_digest(route: str) -> str:
    """sha256 of the route module and every ``continuum`` module it imports (transitively)."""
    pkg = ROOT / "continuum"
    seen: set[Path] = set()
    todo = [_module_path(routes.ROUTES[route])]
    todo.append(pkg / "routes.py")
    while todo:
        p = todo.pop()
        if p is None or p in seen or not p.exists():
            continue
        seen.add(p)
        try:
            tree = ast.parse(p.read_text())
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = p.parent
                    for _ in range(node.level - 1):
                        base = base.parent
                    stem = base.joinpath(*(node.module or "").split(".")) if node.module else base
                    todo.append(_file_of(stem))
                    for a in node.names:
                        todo.append(_file_of(stem / a.name))
                elif node.module and node.module.startswith("continuum"):
                    todo.append(_module_path(node.module))
                    for a in node.names:
                        todo.append(_module_path(f"{node.module}.{a.name}"))
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("continuum"):
                        todo.append(_module_path(a.name))
    h = hashlib.sha256()
    for p in sorted(seen):
        h.update(str(p.relative_to(ROOT)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _module_path(dotted: str) -> Path | None:
    return _file_of(ROOT.joinpath(*dotted.split(".")))


def _file_of(stem: Path) -> Path | None:
    if stem.with_suffix(".py").exists():
        return stem.with_suffix(".py")
    if (stem / "__init__.py").exists():
        return stem / "__init__.py"
    return None


# ---------------------------------------------------------------------- summary
DEFECTS = ("traceback", "hang", "worker_died", "unclassified")


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-route counts (status, status/reason), defects with reproducers, wall times."""
    out: dict[str, Any] = {}
    for route in sorted({r["route"] for r in rows}, key=lambda r: ROUTE_ORDER.index(r) if r in ROUTE_ORDER else 99):
        rs = [r for r in rows if r["route"] == route]
        solved = [r for r in rs if r["outcome"] == "result"]
        walls = sorted(r["wall"] for r in rs if r.get("wall") is not None)
        by_outcome = Counter(r["outcome"] for r in rs)
        s: dict[str, Any] = {
            "cases": len(rs),
            "code": sorted({r["code"] for r in rs}),
            "by_outcome": dict(by_outcome),
            "by_status": dict(Counter(r["status"] for r in solved)),
            "by_status_reason": dict(Counter(f"{r['status']}/{r['reason']}" for r in solved)),
            "by_regime_status": dict(Counter(f"{r['regime']}/{r['status'] or r['outcome']}" for r in rs)),
            "model_rejected": by_outcome.get("model_rejected", 0),
            "tracebacks": by_outcome.get("traceback", 0),
            "hangs": by_outcome.get("hang", 0),
            "worker_deaths": by_outcome.get("worker_died", 0),
            "unclassified": by_outcome.get("unclassified", 0),
            "nan_in_ok_profiles": sum(1 for r in solved if r.get("nonfinite_ok")),
            "nonfinite_values_in_ok": sum(r.get("nonfinite_ok") or 0 for r in solved),
            "implausible_ok": sum(1 for r in solved if r.get("implausible_ok")),
            "summary_not_strict_json": sum(1 for r in solved if r.get("summary_ok") is False),
            "invalid_input_on_accepted_model": sum(1 for r in solved if r["status"] == "invalid_input"),
            "unlabelled_non_ok": sum(1 for r in solved if r["status"] != "ok" and r["reason"] == "unlabelled"),
            "cases_with_warnings": sum(1 for r in solved if r.get("warnings")),
            "warning_kinds": dict(Counter(r["first_warning"] for r in solved if r.get("first_warning")).most_common(8)),
            "wall_s_max": walls[-1] if walls else None,
            "wall_s_median": statistics.median(walls) if walls else None,
            "wall_s_p90": walls[int(0.9 * (len(walls) - 1))] if walls else None,
            "wall_s_total": sum(walls),
        }
        s["reproducers"] = _reproducers(rs)
        out[route] = s
    return out


def _reproducers(rs: list[dict[str, Any]], per_kind: int = 5) -> dict[str, list[dict[str, Any]]]:
    """The first few cases of each defect kind, with what is needed to rerun them."""
    kinds = DEFECT_KINDS
    out = {}
    for kind, pred in kinds.items():
        hits = [r for r in rs if pred(r)]
        if hits:
            out[kind] = [{"count": len(hits)}] + [
                {k: r.get(k) for k in ("index", "regime", "model", "options", "status", "reason", "message",
                                       "implausible_ok", "traceback", "wall")}
                for r in hits[:per_kind]]
    return out


#: what counts as a defect of a case row (the summary's reproducers; `prune` keeps these)
DEFECT_KINDS = {
        "traceback": lambda r: r["outcome"] == "traceback",
        "hang": lambda r: r["outcome"] == "hang",
        "worker_died": lambda r: r["outcome"] == "worker_died",
        "unclassified": lambda r: r["outcome"] == "unclassified",
        "nan_in_ok": lambda r: bool(r.get("nonfinite_ok")),
        "implausible_ok": lambda r: bool(r.get("implausible_ok")),
        "summary_not_strict_json": lambda r: r.get("summary_ok") is False,
        "invalid_input_on_accepted_model": lambda r: r.get("status") == "invalid_input",
        "unlabelled_non_ok": lambda r: r.get("status") not in (None, "ok") and r.get("reason") == "unlabelled",
}


def prune(out_dir: Path) -> dict[str, tuple[int, int]]:
    """Rewrite each case file with the rows of its newest code version and, of older versions,
    only the defect rows (what `--recheck` reruns): the files stay ~1000 rows per route instead
    of growing by a full sample per code change. Returns route -> (rows before, rows after)."""
    done = {}
    for route in routes.ROUTES:
        path = cases_file(out_dir, route)
        rows = load_rows(path)
        if not rows:
            continue
        newest = rows[-1]["code"]
        keep = [r for r in rows if r["code"] == newest or any(pred(r) for pred in DEFECT_KINDS.values())]
        _atomic(path, "".join(json.dumps(r) + "\n" for r in keep))
        done[route] = (len(rows), len(keep))
    return done


def write_outputs(rows: list[dict[str, Any]], out_dir: Path, meta: dict[str, Any], figure: bool = True) -> dict[str, Any]:
    summ = summarise(rows)
    doc = {"benchmark": "continuum stability", "units": "d = rho_p = g = 1; times in wall-clock s",
           **meta, "routes": summ}
    _atomic(out_dir / "stability.json", json.dumps(doc, indent=1, default=str) + "\n")
    lines = ["route,status,reason,count"]
    for route, s in summ.items():
        for key, n in sorted(s["by_status_reason"].items()):
            st, _, rsn = key.partition("/")
            lines.append(f"{route},{st},{rsn},{n}")
        for kind in ("model_rejected",) + DEFECTS:
            n = s["by_outcome"].get(kind, 0)
            if n:
                lines.append(f"{route},{kind},{kind},{n}")
    _atomic(out_dir / "stability.csv", "\n".join(lines) + "\n")
    try:
        if figure:
            _figure(summ, out_dir / "stability.png")
    except Exception as exc:  # a figure is a convenience; the numbers are in the JSON
        print(f"figure not written: {exc}", file=sys.stderr)
    return doc


def _figure(summ: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summ)
    cats = ["ok", "no_steady_state", "diverged", "invalid_input", "model_rejected", "traceback", "hang", "worker_died"]
    colors = ["#2b8a3e", "#1971c2", "#e8590c", "#868e96", "#ced4da", "#c92a2a", "#862e9c", "#000000"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4), gridspec_kw={"wspace": 0.6})
    bottom = np.zeros(len(names))
    for cat, col in zip(cats, colors):
        vals = np.array([summ[n]["by_status"].get(cat, 0) + summ[n]["by_outcome"].get(cat, 0) for n in names], float)
        ax1.bar(names, vals, bottom=bottom, color=col, label=cat)
        bottom += vals
    for x, n in enumerate(names):
        ax1.text(x, bottom[x], str(summ[n]["cases"]), ha="center", va="bottom", fontsize=7)
    ax1.set_ylabel("cases")
    ax1.set_title("outcome per route (sampled hard cases)")
    ax1.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax2.bar(names, [summ[n]["wall_s_median"] or 0 for n in names], label="median")
    ax2.scatter(names, [summ[n]["wall_s_max"] or 0 for n in names], color="k", marker="v", label="max")
    ax2.set_yscale("log")
    ax2.set_ylabel("wall time per case, s")
    ax2.set_title("cost per case (work-budgeted)")
    ax2.legend(fontsize=7)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)


def _atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _drop_partial_line(path: Path) -> None:
    """Cut a last line left without its newline by a killed run, so appends start clean."""
    if not path.exists() or path.stat().st_size == 0:
        return
    data = path.read_bytes()
    if not data.endswith(b"\n"):
        with path.open("r+b") as fh:
            fh.truncate(data.rfind(b"\n") + 1)


def load_rows(path: Path) -> list[dict[str, Any]]:
    """Rows of the case file; a truncated last line (killed mid-write) is ignored."""
    rows = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return rows


# ---------------------------------------------------------------------- driver
def cases_file(out_dir: Path, route: str) -> Path:
    """One case file per route, so routes can run in separate processes side by side."""
    return out_dir / f"stability_cases_{route}.jsonl"


def run_benchmark(route_names: list[str], n: int, seed: int, hang_guard_s: float, out_dir: Path,
                  fresh: bool = False, small: bool = False, progress: bool = True,
                  stop_at: float | None = None, figure: bool = True) -> dict[str, Any]:
    """Run (or resume) the benchmark for ``route_names``; returns the summary document of every
    route with a case file in ``out_dir``. ``stop_at``: epoch seconds after which no new case
    is started (the files stay resumable)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    pool = Pool1(hang_guard_s)
    try:
        for route in route_names:
            path = cases_file(out_dir, route)
            if fresh and path.exists():
                path.unlink()
            code = route_code_digest(route)
            _drop_partial_line(path)
            done = {r["index"] for r in load_rows(path)
                    if r["seed"] == seed and r["code"] == code and r.get("small", False) == small}
            t_route = last = time.perf_counter()
            with path.open("a") as fh:
                for i in range(n):
                    if i in done:
                        continue
                    if stop_at is not None and time.time() > stop_at:
                        break
                    case = make_case(route, i, seed, small)
                    row = {**case, **pool.run(case), "code": code, "small": small}
                    fh.write(json.dumps(row, default=str) + "\n")
                    fh.flush()
                    if progress and (i + 1) % 25 == 0:
                        print(f"{route}: {i + 1}/{n} ({time.perf_counter() - t_route:.0f} s)", flush=True)
                    if time.perf_counter() - last > 120.0:  # keep the summary current during long runs
                        write_summary(out_dir, n, seed, hang_guard_s, small, figure)
                        last = time.perf_counter()
    finally:
        pool.close()
    return write_summary(out_dir, n, seed, hang_guard_s, small, figure)


def write_summary(out_dir: Path, n: int, seed: int, hang_guard_s: float, small: bool,
                  figure: bool = True) -> dict[str, Any]:
    """Summarise every route's case file: per route the rows of its newest code version (the
    version of its last row), with ``code_is_current`` saying whether that is today's code."""
    rows, code_info = [], {}
    for route in [r for r in ROUTE_ORDER if r in routes.ROUTES] + sorted(set(routes.ROUTES) - set(ROUTE_ORDER)):
        mine = [r for r in load_rows(cases_file(out_dir, route)) if r["seed"] == seed and r.get("small", False) == small]
        if not mine:
            continue
        newest = mine[-1]["code"]
        keep = [r for r in mine if r["code"] == newest]
        code_info[route] = {"code": newest, "code_is_current": newest == route_code_digest(route),
                            "rows_of_older_code": len(mine) - len(keep)}
        rows += keep
    meta = {"cases_per_route": n, "seed": seed, "hang_guard_s": hang_guard_s, "small_budgets": small,
            "route_code": code_info, "top_closures": top_closures(),
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    return write_outputs(rows, out_dir, meta, figure)


def is_defect(r: dict[str, Any]) -> bool:
    """A row showing a defect of the route (not of the sampled input)."""
    return (r["outcome"] in DEFECTS or bool(r.get("nonfinite_ok")) or bool(r.get("implausible_ok"))
            or r.get("summary_ok") is False or r.get("status") == "invalid_input")


def recheck(out_dir: Path, hang_guard_s: float) -> dict[str, Any]:
    """Rerun every defect row of any code version on today's code (stored model and options,
    not regenerated: the sampler may have changed); writes ``stability_recheck.json``."""
    pool = Pool1(hang_guard_s)
    out: dict[str, Any] = {}
    try:
        for route in routes.ROUTES:
            seen, rows = set(), []
            for r in load_rows(cases_file(out_dir, route)):
                key = json.dumps([r["model"], r["options"]], sort_keys=True, default=str)
                if is_defect(r) and key not in seen:
                    seen.add(key)
                    case = {k: r[k] for k in ("route", "index", "seed", "regime", "model", "options")}
                    now = pool.run(case)
                    rows.append({"index": r["index"], "code_then": r["code"], "then": [r["outcome"], r.get("status"), r.get("message")],
                                 "now": [now["outcome"], now.get("status"), now.get("message")],
                                 "still_defect": is_defect({**case, **now}), "model": r["model"], "options": r["options"]})
            if rows:
                out[route] = {"rechecked": len(rows), "still_defects": sum(x["still_defect"] for x in rows),
                              "code_now": route_code_digest(route), "cases": rows}
    finally:
        pool.close()
    _atomic(out_dir / "stability_recheck.json", json.dumps(out, indent=1, default=str) + "\n")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--routes", default=None, help="comma-separated routes (default: every available route)")
    ap.add_argument("--n", type=int, default=1000, help="cases per route (default 1000)")
    ap.add_argument("--seed", type=int, default=14, help="seed of the case streams (default 14)")
    ap.add_argument("--hang-guard", type=float, default=300.0, help="seconds before a case counts as a hang (default 300)")
    ap.add_argument("--small", action="store_true", help="the test-suite's smaller work budgets")
    ap.add_argument("--fresh", action="store_true", help="discard earlier cases")
    ap.add_argument("--stop-at", default=None, help="HH:MM (UTC): start no new case after this time")
    ap.add_argument("--out", default=str(RESULTS), help="output directory (default benchmarks/results)")
    ap.add_argument("--summary-only", action="store_true", help="rewrite the summary from the case files, run nothing")
    ap.add_argument("--recheck", action="store_true",
                    help="rerun every defect found (any code version) on today's code -> stability_recheck.json")
    ap.add_argument("--prune", action="store_true",
                    help="drop the rows of older code versions except their defects, then summarise")
    a = ap.parse_args(argv)
    names = a.routes.split(",") if a.routes else [r for r in ROUTE_ORDER if r in routes.available()]
    for r in names:
        if r not in routes.ROUTES:
            ap.error(f"--routes: unknown route {r!r}; known: {', '.join(routes.ROUTES)}")
    if a.n < 1:
        ap.error(f"--n must be >= 1; got {a.n}")
    stop_at = None
    if a.stop_at:
        import calendar

        hh, mm = map(int, a.stop_at.split(":"))
        now = time.gmtime()
        stop_at = calendar.timegm((now.tm_year, now.tm_mon, now.tm_mday, hh, mm, 0, 0, 0, 0))
    if a.recheck:
        for route, r in recheck(Path(a.out), a.hang_guard).items():
            print(f"{route}: {r['rechecked']} defect cases rechecked, {r['still_defects']} still defects")
        return 0
    if a.prune:
        for route, (before, after) in prune(Path(a.out)).items():
            print(f"{route}: {before} rows -> {after} (older code: defects only)")
        a.summary_only = True
    if a.summary_only:
        doc = write_summary(Path(a.out), a.n, a.seed, a.hang_guard, a.small)
    else:
        doc = run_benchmark(names, a.n, a.seed, a.hang_guard, Path(a.out), a.fresh, a.small, stop_at=stop_at)
    for route, s in doc["routes"].items():
        print(f"{route}: {s['cases']} cases, status {s['by_status']}, tracebacks {s['tracebacks']}, hangs {s['hangs']}, "
              f"NaN-ok {s['nan_in_ok_profiles']}, median {s['wall_s_median']}, max {s['wall_s_max']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
