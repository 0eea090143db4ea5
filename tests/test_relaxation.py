"""The FiPy relaxation route (continuum/relaxation/): numerics, closures, budgets, conservation.

Units d = ρ_p = g = 1. Runs are kept short (coarse grids, work budgets in steps and simulated
time; no verdict depends on the clock); the BVP ⇄ FiPy cross-validation is in
tests/test_bvp_vs_fipy.py and validation/bvp_vs_fipy.py. Slow cases: ``pytest -m slow
tests/test_relaxation.py``.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from continuum import constitutive as c
from continuum import relaxation as R
from continuum import routes
from continuum.model import EKTModel
from continuum.result import STATUSES

HAVE_BVP = importlib.util.find_spec("continuum.bvp") is not None
needs_bvp = pytest.mark.skipif(not HAVE_BVP, reason="continuum/bvp.py (the BVP route) is not in this tree yet")


def _bvp_ok_case():
    # the full-pressure top closure f1(ν_t) T_t = 0.039: the BVP route has a verified steady
    # state at e_n = 0.5, θ = 24° (with the printed closure it has none)
    m = EKTModel(en=0.5, theta_deg=24.0, top="full_pressure")
    r = routes.solve("bvp", m, tol=1e-6)
    if r.status != "ok":
        pytest.skip(f"BVP route did not verify its steady solution here: {r.message}")
    return m, r


@pytest.fixture(scope="module")
def bvp_case():
    return _bvp_ok_case()


# ---------------------------------------------------------------- pure pieces
@settings(max_examples=60, deadline=None)
@given(p=st.floats(1e-3, 50.0), T=st.floats(1e-9, 10.0), en=st.floats(0.3, 1.0))
def test_invert_pressure_solves_p_f1_T(p, T, en):
    m = EKTModel(en=en, theta_deg=25.0)
    nu = R.invert_pressure(m, p, T)
    assert 0.0 < nu[0] < m.nu_c
    # relative accuracy limited by the spacing of doubles near ν_c: f1 ∝ 1/(ν_c − ν) there
    gap = m.nu_c - nu[0]
    rel_tol = max(1e-12, 8 * np.spacing(m.nu_c) / gap)
    assert float(c.f1(nu, en, m.nu_c)[0]) * T == pytest.approx(p, rel=rel_tol)


def test_invert_pressure_tends_to_nu_c_as_T_vanishes():
    m = EKTModel(en=0.7, theta_deg=26.0)
    T = np.geomspace(1.0, 1e-12, 13)
    nu = R.invert_pressure(m, np.full_like(T, 2.0), T)
    assert np.all(np.diff(nu) > 0) and nu[-1] > m.nu_c - 1e-9
    with pytest.raises(ValueError, match="T > 0"):
        R.invert_pressure(m, 1.0, 0.0)


@pytest.mark.parametrize("nu0", [0.2, 0.45, 0.55, 0.585])
def test_heat_capacity_is_the_compression_work(nu0):
    # −p ∂(1/ν)/∂t at fixed p = [p/ν² ∂ν/∂T|_p] ∂T/∂t: compare the closed form with a centred
    # difference of the inverted ν(p, T) (relative step 1e-6: truncation error ~1e-12).
    m = EKTModel(en=0.6, theta_deg=25.0)
    T0 = 0.1
    p = float(c.f1(nu0, m.en, m.nu_c)) * T0
    h = 1e-6 * T0
    dnu_dT = (R.invert_pressure(m, p, T0 + h)[0] - R.invert_pressure(m, p, T0 - h)[0]) / (2 * h)
    extra = -p / nu0**2 * dnu_dT
    assert R.heat_capacity(m, nu0) - 1.5 == pytest.approx(extra, rel=1e-6)
    assert R.heat_capacity(m, nu0, compression=False) == 1.5


# ---------------------------------------------------------------- cross-validation with the BVP
def _deviation(prof: dict, ref: dict) -> dict[str, float]:
    """Max deviations of ν (absolute), u and T (relative to their maxima) on the relaxation's faces."""
    out = {}
    for k in ("nu", "u", "T"):
        r = np.interp(prof["z"], ref["z"], ref[k])
        scale = 1.0 if k == "nu" else float(np.max(np.abs(ref[k])))
        out[k] = float(np.max(np.abs(prof[k] - r))) / scale
    return out


@needs_bvp
def test_bvp_steady_state_is_a_fixed_point_of_the_discrete_relaxation(bvp_case):
    # Start from the BVP's verified steady profile and relax briefly (t = 0.02, far shorter than
    # the momentum and energy diffusion times ~10²): the relaxation's discrete steady operator
    # must agree with the BVP's solution up to its own discretisation error, which must shrink
    # with refinement (second order expected and measured: ×4 per doubling for ν, T and h, u
    # reaching it from 100 cells; ≥ 2.5× demanded), and be small on the finest grid.
    m, b = bvp_case
    devs = []
    for n in (100, 200, 400):
        run = R.relax(m, cells=n, initial=b, t_max=0.02, dt0=1e-3, dt_max=5e-3)
        devs.append(_deviation(R.profile(run), b.profile))
    for k in ("nu", "u", "T"):
        e = [d[k] for d in devs]
        assert e[1] < e[0] / 2.5 and e[2] < e[1] / 2.5, (k, e)
    assert devs[-1]["nu"] < 1e-3 and devs[-1]["u"] < 1e-3 and devs[-1]["T"] < 1e-3, devs[-1]


@pytest.mark.slow
@needs_bvp
def test_bvp_steady_state_is_the_relaxations_attractor(bvp_case):
    # With the full-pressure closure the BVP's steady state is also the steady state the
    # relaxation settles on from it (t → steady): the FiPy state at 100 cells must be "ok" and
    # differ from the BVP only by FiPy's grid error at that resolution (the fixed-point test
    # above measures ~5e-3 in ν, T at 100 cells; 2e-2 leaves a factor 4 for the longer run's
    # relaxation of the top layer within the same discretisation).
    m, b = bvp_case
    r = R.solve(m, cells=100, initial=b, tol=1e-8)
    assert r.status == "ok", r.message
    dev = _deviation(r.profile, b.profile)
    assert max(dev.values()) < 2e-2, dev


def test_verdict_within_a_work_budget():
    # e_n = 0.7, θ = 28°: no steady state in the paper and the BVP route. Within a budget of 15
    # time steps the verdict may be "budget_exhausted" (status "diverged", never a physics
    # verdict), and it must carry its evidence; the budget is counted in steps, not seconds.
    m = EKTModel(en=0.7, theta_deg=28.0)
    r = routes.solve("fipy", m, cells=20, max_steps=15)
    assert r.status in STATUSES and r.status != "invalid_input"
    assert r.extra["verdict"] in ("steady", "top_condition_unmet", "accelerating", "arrested", "budget_exhausted")
    assert r.extra["steps"] + r.extra["rejected"] <= 15
    if r.extra["verdict"] == "budget_exhausted":
        assert r.status == "diverged" and "before a verdict" in r.extra["reason"]
        assert r.message.startswith("budget_exhausted: ") and r.message.count("budget_exhausted") == 1
    if r.status != "ok":
        assert len(r.extra["series"]["t"]) >= 2 and r.extra["reason"]


def test_same_verdict_on_a_slow_machine(monkeypatch):
    # The same input gives the same verdict and the same steps whatever the speed of
    # the machine. A clock running 50x fast (every second of work looks like 50) must change
    # nothing: no decision may read the clock below the hang guard.
    from continuum.relaxation import stepping

    m = EKTModel(en=0.5, theta_deg=24.0, top="full_pressure")
    kw = dict(cells=10, t_max=5.0, max_steps=6)
    normal = R.solve(m, **kw)
    real = stepping.time.perf_counter
    t0 = real()
    monkeypatch.setattr(stepping.time, "perf_counter", lambda: t0 + 50.0 * (real() - t0))
    slow = R.solve(m, **kw)
    assert (slow.status, slow.extra["verdict"]) == (normal.status, normal.extra["verdict"])
    assert (slow.extra["steps"], slow.extra["rejected"], slow.extra["sweeps"]) == (
        normal.extra["steps"], normal.extra["rejected"], normal.extra["sweeps"])
    np.testing.assert_array_equal(slow.profile["u"], normal.profile["u"])


def test_hang_guard_is_budget_exhausted_not_physics(monkeypatch):
    # the wall-clock hang guard, when hit, is reported as "diverged"/"budget_exhausted"
    from continuum.relaxation import stepping

    ticks = iter(range(0, 10**9, 1000))  # every reading of the clock advances 1000 s
    monkeypatch.setattr(stepping.time, "perf_counter", lambda: float(next(ticks)))
    r = R.solve(EKTModel(en=0.5, theta_deg=24.0), cells=8, time_limit_s=1500.0)
    assert r.status == "diverged" and r.extra["verdict"] == "budget_exhausted", r.message
    assert "hang guard" in r.extra["reason"]


ARREST = dict(en=0.5, theta_deg=16.0, holdup=4.0)


def _arrest_run(cells: int):
    r = R.solve(EKTModel(**ARREST), cells=cells)
    assert r.status == "no_steady_state" and r.extra["verdict"] == "arrested", r.message
    return r


@pytest.mark.slow
def test_arrest_is_classified_with_physical_evidence():
    # θ = 16° (below the flowing range; thin layer M = 4 so it is quick): the column decelerates
    # at a nearly constant rate and stops, T → 0 and ν → ν_c. To be told apart from an artefact the
    # verdict must close the discrete column momentum budget over the last step to 20 % of the
    # deceleration (sweeps converged to 5 % of each step's change in u and in T) and show the
    # arrest signature ν → ν_c, T → 0 with a negative column acceleration.
    m = EKTModel(**ARREST)
    r = _arrest_run(12)
    assert r.extra["momentum_check"] < 0.2
    assert r.profile["nu"].max() > m.nu_c - 1e-4 and r.extra["series"]["max_T"][-1] < 1e-3
    assert r.extra["acceleration"] < 0 and r.extra["series"]["mean_u"][-1] < 0.02 * max(r.extra["series"]["mean_u"])


@pytest.mark.slow
def test_arrest_time_is_grid_independent():
    # the stopping time is physics, not resolution: 12 vs 24 cells agree to 10 % (coarse grids)
    stops = [_arrest_run(n).extra["t_final"] for n in (12, 24)]
    assert stops[0] == pytest.approx(stops[1], rel=0.1)


# ---------------------------------------------------------------- stability
@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    en=st.floats(0.3, 0.95),
    theta=st.floats(15.0, 35.0),
    holdup=st.floats(2.0, 20.0),
    cells=st.sampled_from([6, 12, 30, 80]),
    dt0=st.sampled_from([1e-3, 1.0, 1e3]),
    top=st.sampled_from(["printed", "full_pressure", "printed_cos", "mfp_ballistic"]),
)
def test_no_silent_nan(en, theta, holdup, cells, dt0, top):
    m = EKTModel(en=en, theta_deg=theta, holdup=holdup, top=top)
    r = R.solve(m, cells=cells, t_max=2.0, max_steps=5, max_sweeps=10, dt0=dt0)
    assert r.status in STATUSES
    for k, v in r.profile.items():
        assert np.all(np.isfinite(v)), k
    if r.profile:
        assert np.all(r.profile["T"] > 0) and np.all(r.profile["nu"] < m.nu_c)
    json.dumps(r.summary())  # strict JSON (NaN → null)


def test_large_time_step_is_cut_back_not_accepted():
    # A first step of 10² (d/g)^½ from the algebraic state: the controller must reject it (large
    # relative change in T or failed sweeps) and continue with a finite, positive state that agrees
    # with a run started with a small step (same physics, only the step history differs).
    m = EKTModel(en=0.5, theta_deg=24.0)
    big = R.relax(m, cells=20, t_max=0.3, dt0=1e2, max_sweeps=10)
    small = R.relax(m, cells=20, t_max=0.3, dt0=1e-3, max_sweeps=10)
    assert big.rejected > 0
    assert np.all(np.isfinite(big.u)) and np.all(big.T > 0)
    # both at t ≈ 0.3 (first-order time error ∝ Δt; agreement to 5 % of the velocity scale)
    ub = np.interp(0.3, big.series["t"], big.series["mean_u"])
    us = np.interp(0.3, small.series["t"], small.series["mean_u"])
    assert ub == pytest.approx(us, rel=0.05)


# ---------------------------------------------------------------- conservation
def _steady_runs(grids, dt0=1e-3):
    # The full-pressure top closure (f1(ν_t) T_t = 0.039) reaches a steady state ("ok").
    m = EKTModel(en=0.5, theta_deg=24.0, top="full_pressure")
    runs = {n: R.relax(m, cells=n, dt0=dt0) for n in grids}
    for n, run in runs.items():
        assert run.status == "ok", (n, run.reason)
    return m, runs


@pytest.fixture(scope="module")
def steady_dilute():
    return _steady_runs((16,), dt0=0.05)


@pytest.mark.slow
def test_full_pressure_closure_holds_on_the_steady_state(steady_dilute):
    # boundary.top_residuals (pressure, shear, flux) evaluated independently at FiPy's top face:
    # the closure is imposed there, so each must vanish to the pressure inversion's round-off.
    m, runs = steady_dilute
    for run in runs.values():
        assert np.max(np.abs(R.top_residuals(run))) < 1e-9, R.top_residuals(run)
        assert R.classify(run)[0] == "ok"


@pytest.mark.slow
@pytest.mark.parametrize("top", ["printed", "printed_cos", "mfp_ballistic"])
def test_nuT_closures_are_met_or_reported_unmet(top):
    # A "nuT" closure ν_t T_t = c: a steady state is "ok" only if the closure holds there
    # (residuals ~ 0); otherwise ν_t was capped and the verdict says so, with the evidence
    # ν_t T_t < c (pressure residual ln(ν_t T_t / c) < 0), shear and flux still imposed.
    m = EKTModel(en=0.5, theta_deg=26.0, top=top)
    r = R.solve(m, cells=30, tol=1e-5)
    res = r.extra["top_residuals"]
    assert abs(res[1]) < 1e-12 and abs(res[2]) < 1e-12, res
    if r.status == "ok":
        assert abs(res[0]) < 1e-9, res
    else:
        assert r.extra["verdict"] in ("top_condition_unmet", "accelerating"), r.message
        if r.extra["verdict"] == "top_condition_unmet":
            assert res[0] < -1e-3 and not r.extra["top_condition_met"], res


def test_top_pressure_alias_is_the_closure():
    # the former FiPy option is an alias: same model after mapping, contradictions rejected
    m = EKTModel(en=0.5, theta_deg=24.0)
    assert R.with_top_alias(m, "dilute") == m.with_(top="full_pressure")
    assert R.with_top_alias(m, "nuT") == m
    with pytest.raises(ValueError, match="top_pressure"):
        R.with_top_alias(m.with_(top="mfp_ballistic"), "dilute")
    r = R.solve(m, cells=8, max_steps=3, top_pressure="dilute")
    assert r.extra["top"] == "full_pressure" and r.extra["top_pressure"] == "dilute"


def test_mass_is_exact_in_the_mass_coordinate():
    # Σ ν_i Δz_i over the cells (Δz_i = Δm/ν_i) is M to round-off along the way (transient states
    # far from steady, of two closures), while h itself moves; the steady case is in the slow test
    m = EKTModel(en=0.5, theta_deg=24.0, top="full_pressure")
    states = [R.relax(m, cells=20, t_max=t, dt0=0.05) for t in (0.05, 0.3)]
    states.append(R.relax(m.with_(top="printed"), cells=20, t_max=0.3, dt0=0.05))
    for run in states:
        z = R.profile(run)["z"]
        assert float(np.sum(run.d.nu * np.diff(z))) == pytest.approx(m.holdup, rel=1e-13)
    assert len({round(float(R.profile(r)["z"][-1]), 6) for r in states}) > 1  # h differs


def test_top_closure_is_imposed_at_every_iterate():
    # boundary.top_residuals (pressure, shear, flux) evaluated independently at FiPy's top face
    # of a transient full-pressure state: the closure is imposed at every iterate, so each must
    # vanish to the pressure inversion's round-off (the steady state: slow test below)
    m = EKTModel(en=0.5, theta_deg=24.0, top="full_pressure")
    run = R.relax(m, cells=20, t_max=0.3, dt0=0.05)
    assert np.max(np.abs(R.top_residuals(run))) < 1e-9, R.top_residuals(run)


@pytest.mark.slow
def test_mass_is_exact_at_steady_state(steady_dilute):
    m, runs = steady_dilute
    for run in runs.values():
        z = R.profile(run)["z"]
        assert float(np.sum(run.d.nu * np.diff(z))) == pytest.approx(m.holdup, rel=1e-13)


@pytest.mark.slow
def test_steady_energy_balance():
    # ∫(s u′ − Γ) dz = Q_t − Q_b (eq. 20 integrated), evaluated independently of the solver's
    # discrete sums: trapezoid over the face profile with u′ = s/(f2 T^½), Γ = f3 T^{3/2}/L (eqs.
    # 22, 23, 28). The mismatch is discretisation error: it must shrink with the grid and be a
    # small fraction of the production.
    m, runs = _steady_runs((25, 50))
    errs = []
    for n, run in sorted(runs.items()):
        p = R.profile(run)
        f = m.functions(p["nu"])
        u_z = p["s"] / (f["f2"] * np.sqrt(p["T"]))
        L = m.correlation_length(p["nu"], u_z, p["T"])
        net = p["s"] * u_z - f["f3"] * p["T"] ** 1.5 / L
        lhs = float(np.sum(0.5 * (net[1:] + net[:-1]) * np.diff(p["z"])))
        rhs = float(p["Q"][-1] - p["Q"][0])
        prod = float(np.sum(0.5 * ((p["s"] * u_z)[1:] + (p["s"] * u_z)[:-1]) * np.diff(p["z"])))
        errs.append(abs(lhs - rhs) / prod)
        # the solver's own discrete budget closes to its sweep tolerance
        bal = R.energy_balance(run)
        assert bal["net"] == pytest.approx(bal["Q_t_minus_Q_b"], rel=1e-3, abs=1e-6)
    assert errs[1] < errs[0] and errs[1] < 0.05, errs


# ---------------------------------------------------------------- contract
def test_invalid_options_are_classified():
    m = EKTModel(en=0.5, theta_deg=24.0)
    assert routes.solve("fipy", m, cells=2).status == "invalid_input"
    assert routes.solve("fipy", m, tol=0.0).status == "invalid_input"
    assert routes.solve("fipy", m, top_pressure="other").status == "invalid_input"


def test_cli_solve_fipy_json_contract(tmp_path):
    harness = Path(sys.executable).with_name("harness")
    cmd = [str(harness)] if harness.exists() else [sys.executable, "-m", "harness.cli"]
    cmd += ["solve", "--route", "fipy", "--en", "0.5", "--theta", "24", "--cells", "8", "--tol", "1e-2",
            "--json", "--out", str(tmp_path)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=170, env=dict(os.environ))
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["route"] == "fipy" and d["status"] in STATUSES and d["cells"] == 8
    for k in ("t_final", "steps", "cells", "residual", "verdict", "reason", "mass"):
        assert k in d
    assert math.isclose(d["mass"], d["model"]["holdup"], rel_tol=1e-12)
    assert (tmp_path / "result.json").exists()
