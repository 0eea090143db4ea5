"""Hard cases, small: the stability benchmark's case generator, at the suite's size.

For every available continuum route, ``N_CASES`` (30; 10 for bvp and fipy) reproducible parameter sets (fixed seed;
e_n, θ, μ, hold-up, sidewalls, closures and variants, ν → ν_c, angles without steady state,
thin dilute layers) with small WORK budgets (nodes, right-hand-side evaluations, time steps)
go through ``continuum.routes.solve`` in a worker process. The verdicts themselves are not
asserted (they are physics, and budgets may end a case either way); what must hold for every
case is what the contract of ``SolveResult`` promises: no exception escapes ``solve``, every
status is one of ``STATUSES`` with a message, an "ok" profile is finite, and nothing hangs.

The hang guard (``HANG_GUARD_S`` per case) is a wall-clock limit only to turn a hang into a
failure instead of a stuck suite; it is ~100 × the budgeted cost of a case, so it decides
nothing on a slow machine. The large version (1000 cases per route) is
``benchmarks/bench_stability.py``.
"""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import pytest

from continuum import routes
from continuum.result import STATUSES, SolveResult

_path = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_stability.py"
_spec = importlib.util.spec_from_file_location("bench_stability", _path)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

#: Cases per route. The BVP and FiPy routes cost ~0.5-2 s per case even at the smallest budgets
#: (FiPy's set-up, solve_bvp's first solves), so they get fewer to keep this file near 40 s.
N_CASES = {"bvp": 10, "fipy": 10}
N_DEFAULT = 30
SEED = 2026
#: Wide hang guard per case (s): small-budget cases take ~0.01-1 s each on this machine.
HANG_GUARD_S = 120.0
ROUTES = [r for r in bench.ROUTE_ORDER if r in routes.available()]


@pytest.fixture(scope="module")
def pool():
    p = bench.Pool1(HANG_GUARD_S)
    yield p
    p.close()


def _describe(row: dict) -> str:
    return (f"case {row['index']} ({row['regime']}): model={row['model']} options={row['options']} -> "
            f"{row['outcome']} {row.get('status')} {row.get('message')}\n{row.get('traceback') or ''}")


#: Defects found by this test in route files it does not own (reported with reproducer and fix);
#: strict, so the marker must go the day the route is fixed.
KNOWN: dict[str, str] = {}


@pytest.mark.parametrize("route", [pytest.param(r, marks=[pytest.mark.xfail(strict=True, reason=KNOWN[r])] if r in KNOWN else [])
                                   for r in ROUTES])
def test_hard_cases_never_crash_hang_or_return_nan(route, pool):
    n_cases = N_CASES.get(route, N_DEFAULT)
    rows = []
    for i in range(n_cases):
        case = bench.make_case(route, i, SEED, small=True)
        rows.append({**case, **pool.run(case)})
    defects = [r for r in rows if r["outcome"] in bench.DEFECTS]
    assert not defects, "\n".join(_describe(r) for r in defects[:3])
    solved = [r for r in rows if r["outcome"] == "result"]
    assert all(r["status"] in STATUSES and r["message"] for r in solved), [
        _describe(r) for r in solved if not (r["status"] in STATUSES and r["message"])][:3]
    nan_ok = [r for r in solved if r["nonfinite_ok"]]
    assert not nan_ok, "\n".join(_describe(r) for r in nan_ok[:3])
    # the sampler stays inside every documented option range, so "invalid_input" for a model the
    # model accepted means the route hit its own domain checks on an iterate (a numerical failure)
    rejected = [r for r in solved if r["status"] == "invalid_input"]
    assert not rejected, "\n".join(_describe(r) for r in rejected[:3])
    # every verdict other than "ok" names its reason in a machine-readable label
    unlabelled = [r for r in solved if r["status"] != "ok" and r["reason"] == "unlabelled"]
    assert not unlabelled, "\n".join(_describe(r) for r in unlabelled[:3])
    not_json = [r for r in solved if not r["summary_ok"]]
    assert not not_json, "\n".join(_describe(r) + r.get("summary_error", "") for r in not_json[:3])
    # the sample must reach the solver: model rejections are the loader's job and stay a minority
    assert len(solved) >= n_cases // 2, f"only {len(solved)} of {n_cases} cases reached {route}"


def test_cases_are_reproducible():
    # the benchmark is resumable by case index only if case i is the same dict every time
    a = [bench.make_case("bvp", i, SEED) for i in range(5)]
    b = [bench.make_case("bvp", i, SEED) for i in range(5)]
    assert a == b and a[0] != a[1]
    assert bench.make_case("fipy", 3, SEED)["model"] != bench.make_case("fipy", 3, SEED + 1)["model"]


def test_sampler_covers_the_hard_regions():
    # over 400 draws every regime and every model switch must occur (p >= 0.1 each: a miss has
    # probability < 0.9^400 ~ 5e-19)
    import numpy as np

    rng = np.random.default_rng(0)
    draws = [bench.sample_model(rng) for _ in range(400)]
    regimes = {r for r, _ in draws}
    assert regimes == {"paper", "wide", "near_nu_c", "steep", "thin_dilute", "shallow"}
    keys = set().union(*(m for _, m in draws))
    for k in ("sidewalls", "correlation", "nu_f", "richman_P", "L_floor", "top_scale", "top_shear_scale",
              "base", "edge_gap", "nu_c"):
        assert k in keys, k
    assert min(m["holdup"] for _, m in draws) < 0.2  # thin dilute layers
    assert max(m["theta_deg"] for _, m in draws) > 60  # far beyond any steady state


# ---------------------------------------------------------------------- the detectors can fail
def _sleeper(case):
    time.sleep(30)
    return {"outcome": "result"}


def test_hang_guard_counts_a_hang():
    p = bench.Pool1(0.5, func=_sleeper)
    try:
        row = p.run({"route": "x"})
    finally:
        p.close()
    assert row["outcome"] == "hang"


def _dier(case):
    import os

    os._exit(3)


def test_worker_death_is_counted():
    p = bench.Pool1(30.0, func=_dier)
    try:
        row = p.run({"route": "x"})
    finally:
        p.close()
    assert row["outcome"] == "worker_died"


def test_exception_escaping_solve_is_a_traceback(monkeypatch):
    def boom(route, model, **options):
        raise RuntimeError("escaped")

    monkeypatch.setattr(bench.routes, "solve", boom)
    row = bench.run_case({"route": "algebraic", "model": {"en": 0.7, "theta_deg": 26.0}, "options": {}})
    assert row["outcome"] == "traceback" and "escaped" in row["message"]


def test_nan_in_an_ok_profile_is_counted():
    import numpy as np

    prof = {k: np.ones(3) for k in ("z", "nu", "s", "u", "Q", "T", "p")}
    res = SolveResult("ok", "fine", "algebraic", {}, prof)
    res.profile["T"] = np.array([1.0, np.nan, np.inf])  # after construction, as a buggy route might
    assert bench.nonfinite_in_ok(res) == 2


def test_benchmark_resumes_after_a_kill_mid_write(tmp_path):
    # a killed benchmark leaves a truncated last line: the rerun ignores it, redoes that case
    # and skips the ones already done
    bench.run_benchmark(["algebraic"], 3, SEED, 60.0, tmp_path, progress=False, figure=False)
    path = bench.cases_file(tmp_path, "algebraic")
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:2]) + "\n" + lines[2][: len(lines[2]) // 2])
    doc = bench.run_benchmark(["algebraic"], 4, SEED, 60.0, tmp_path, progress=False, figure=False)
    rows = bench.load_rows(path)
    assert sorted(r["index"] for r in rows) == [0, 1, 2, 3]
    assert doc["routes"]["algebraic"]["cases"] == 4
    assert (tmp_path / "stability.json").exists() and (tmp_path / "stability.csv").exists()
