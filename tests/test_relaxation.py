"""The FiPy relaxation route (continuum/relaxation.py): numerics, conservation, cross-validation.

Units d = ρ_p = g = 1. Runs are kept short (coarse grids, wall-clock limits); the long
cross-validation against the BVP route is in benchmarks/bench_fipy.py and the verdicts at the
paper's cases in validation/fipy_verdicts.py.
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

#: Factor on the top shear stress at which the BVP route has a verified steady solution for
#: e_n = 0.5, θ = 24° (tests/test_bvp.py); with the printed top condition it has none.
SIGMA_OK = 10.0


def _bvp_ok_case():
    from continuum import bvp

    m = bvp.with_top_shear_scale(EKTModel(en=0.5, theta_deg=24.0), SIGMA_OK)
    r = bvp.solve(m, tol=1e-6)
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
        run = R.relax(m, cells=n, initial=b, t_max=0.02, dt0=1e-3, dt_max=5e-3, time_limit_s=60)
        devs.append(_deviation(R.profile(run), b.profile))
    for k in ("nu", "u", "T"):
        e = [d[k] for d in devs]
        assert e[1] < e[0] / 2.5 and e[2] < e[1] / 2.5, (k, e)
    assert devs[-1]["nu"] < 1e-3 and devs[-1]["u"] < 1e-3 and devs[-1]["T"] < 1e-3, devs[-1]


@needs_bvp
def test_bvp_steady_state_long_time_verdict_is_recorded(bvp_case):
    # Finding (benchmarks/results/fipy.json): started from the BVP's steady state, the transient
    # leaves it — the top layer compacts (ν_t rises towards the cap, T_t falls) with an e-folding
    # time ~0.1–0.2 (d/g)^½ that does not depend on Δt or the grid, only the seed (the
    # discretisation mismatch) shrinks with refinement. The relaxation then settles on a steady
    # flow whose top temperature admits no root of ν_t T_t = 0.039: the verdict must be a
    # classified one with its evidence, and the BVP state must indeed have been left.
    m, b = bvp_case
    r = R.solve(m, cells=50, initial=b, time_limit_s=180)
    assert r.status in ("ok", "no_steady_state"), r.message
    ex = r.extra
    for k in ("t_final", "steps", "cells", "residual", "verdict", "reason"):
        assert k in ex
    if r.status == "ok":  # would mean the BVP state is an attractor: then it must be the same state
        assert _deviation(r.profile, b.profile)["nu"] < 1e-2
    else:
        assert ex["verdict"] in ("top_condition_unmet", "accelerating", "arrested")
        assert {"mean_u", "max_T", "h", "nu_t", "T_t"} <= set(ex["series"])
        if ex["verdict"] == "top_condition_unmet":
            # evidence: the top of the relaxed state violates eq. 36 by more than its tolerance
            assert ex["nu_t_T_t"] < 0.5 * m.top_nuT


def test_paper_case_verdict_in_bounded_time():
    # e_n = 0.7, θ = 28°: the paper and the BVP route find no steady solution (accelerating). The
    # relaxation's column still gains speed at t ~ 10³ with a slowly decaying d<u>/dt (see
    # validation/results/fipy_verdicts.csv): within this budget the verdict may be "undecided",
    # but it must come within the wall-clock limit (+ one step's slack) and carry its evidence.
    m = EKTModel(en=0.7, theta_deg=28.0)
    r = routes.solve("fipy", m, cells=40, time_limit_s=25)
    assert r.wall_time_s < 25 + 15
    assert r.status in STATUSES and r.status != "invalid_input"
    assert r.extra["verdict"] in ("steady", "top_condition_unmet", "accelerating", "arrested", "undecided")
    if r.status != "ok":
        assert len(r.extra["series"]["t"]) >= 2 and r.extra["reason"]


ARREST = dict(en=0.5, theta_deg=16.0, holdup=4.0)


def _arrest_run(cells: int):
    r = R.solve(EKTModel(**ARREST), cells=cells, time_limit_s=150)
    assert r.status == "no_steady_state" and r.extra["verdict"] == "arrested", r.message
    return r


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
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    en=st.floats(0.3, 0.95),
    theta=st.floats(15.0, 35.0),
    holdup=st.floats(2.0, 20.0),
    cells=st.sampled_from([6, 12, 30, 80]),
    dt0=st.sampled_from([1e-3, 1.0, 1e3]),
)
def test_no_silent_nan(en, theta, holdup, cells, dt0):
    m = EKTModel(en=en, theta_deg=theta, holdup=holdup)
    r = R.solve(m, cells=cells, t_max=2.0, time_limit_s=4.0, dt0=dt0)
    assert r.status in STATUSES
    for k, v in r.profile.items():
        assert np.all(np.isfinite(v)), k
    if r.profile:
        assert np.all(r.profile["T"] > 0) and np.all(r.profile["nu"] < m.nu_c)
    json.dumps(r.summary())  # strict JSON (NaN → null)


def test_large_time_step_is_cut_back_not_accepted():
    # A first step of 10⁴ (d/g)^½ from the algebraic state: the controller must reject it (large
    # relative change in T or failed sweeps) and continue with a finite, positive state that agrees
    # with a run started with a small step (same physics, only the step history differs).
    m = EKTModel(en=0.5, theta_deg=24.0)
    big = R.relax(m, cells=30, t_max=1.0, dt0=1e4, time_limit_s=30)
    small = R.relax(m, cells=30, t_max=1.0, dt0=1e-3, time_limit_s=30)
    assert big.rejected > 0
    assert np.all(np.isfinite(big.u)) and np.all(big.T > 0)
    # both at t ≈ 1 (first-order time error ∝ Δt; agreement to 5 % of the velocity scale)
    ub = np.interp(1.0, big.series["t"], big.series["mean_u"])
    us = np.interp(1.0, small.series["t"], small.series["mean_u"])
    assert ub == pytest.approx(us, rel=0.05)


# ---------------------------------------------------------------- conservation
@pytest.fixture(scope="module")
def steady_dilute():
    # The dilute-pressure variant of the top (p_t = 0.039) reaches a steady state ("ok").
    m = EKTModel(en=0.5, theta_deg=24.0)
    runs = {n: R.relax(m, cells=n, top_pressure="dilute", time_limit_s=180) for n in (25, 50)}
    for n, run in runs.items():
        assert run.status == "ok", (n, run.reason)
    return m, runs


def test_mass_is_exact_in_the_mass_coordinate(steady_dilute):
    m, runs = steady_dilute
    # Σ ν_i Δz_i over the cells (Δz_i = Δm/ν_i) is M to round-off, at steady state and along the
    # way (a transient state at t = 0.3, far from steady), while h itself moves
    states = list(runs.values()) + [R.relax(m, cells=40, t_max=0.3, time_limit_s=20)]
    for run in states:
        z = R.profile(run)["z"]
        assert float(np.sum(run.d.nu * np.diff(z))) == pytest.approx(m.holdup, rel=1e-13)
    assert len({round(float(R.profile(r)["z"][-1]), 6) for r in states}) > 1  # h differs


def test_steady_energy_balance(steady_dilute):
    # ∫(s u′ − Γ) dz = Q_t − Q_b (eq. 20 integrated), evaluated independently of the solver's
    # discrete sums: trapezoid over the face profile with u′ = s/(f2 T^½), Γ = f3 T^{3/2}/L (eqs.
    # 22, 23, 28). The mismatch is discretisation error: it must shrink with the grid and be a
    # small fraction of the production.
    m, runs = steady_dilute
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
    cmd += ["solve", "--route", "fipy", "--en", "0.5", "--theta", "24", "--cells", "16", "--tol", "1e-4",
            "--json", "--out", str(tmp_path)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=170, env=dict(os.environ))
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["route"] == "fipy" and d["status"] in STATUSES and d["cells"] == 16
    for k in ("t_final", "steps", "cells", "residual", "verdict", "reason", "mass"):
        assert k in d
    assert math.isclose(d["mass"], d["model"]["holdup"], rel_tol=1e-12)
    assert (tmp_path / "result.json").exists()
