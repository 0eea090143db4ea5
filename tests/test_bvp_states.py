"""More than one steady state: the top-down scan of `continuum.bvp_states` and its CLI.

The reference case is e_n = 0.7, θ = 29°, printed top (eq. 36), where the BVP route's own
starts converge to a dilute state (h ≈ 66.6, ν_max ≈ 0.17) while a second, denser state
(h ≈ 44.4, ν_max ≈ 0.39) satisfies the same equations and boundary conditions.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from continuum import boundary
from continuum.bvp_states import polish, scan, scan_states, top_down_shot
from continuum.model import EKTModel

M29 = EKTModel(en=0.7, theta_deg=29.0)


def _momentum_and_mass(model, prof):
    """Independent of the solver: eq. 31 integrates to s_b = s_t + sin θ ∫ν dz (no sidewalls), and
    ∫ν dz over the profile is the hold-up (eq. 35 with eqs. 41-42); trapezoid on the fine profile."""
    mass = float(np.trapezoid(prof["nu"], prof["z"]))
    s_t = boundary.top_shear(model, boundary.top_pressure_target(model))
    return float(prof["s"][0]), s_t + math.sin(model.theta) * mass, mass


@pytest.fixture(scope="module")
def dense_top_scan():
    """The scan restricted to dense tops (ν_t in [0.2, 0.3]), where the second state lies."""
    return scan(M29, n_scan=6, nu_t_range=(0.2, 0.3))


def test_the_scan_finds_and_verifies_the_dense_state_the_route_misses(dense_top_scan):
    _grid, brackets = dense_top_scan
    found, polished = polish(M29, brackets)
    assert len(brackets) >= 1 and polished >= 1
    assert len(found) == 1
    r, how = found[0]
    assert r.ok and "top-down scan" in how and r.extra["checks"]["ok"]
    prof = r.profile
    # a denser interior than the route's dilute state (ν_max 0.167): the state is a different one
    assert 0.3 < float(np.max(prof["nu"])) < 0.5
    assert 35.0 < float(prof["z"][-1]) < 55.0
    s_b, s_b_balance, mass = _momentum_and_mass(M29, prof)
    # tolerances: collocation tol 1e-6 and the 201-point profile's trapezoid error (~1e-4 relative)
    assert mass == pytest.approx(M29.holdup, rel=1e-3)
    assert s_b == pytest.approx(s_b_balance, rel=1e-3)


def test_the_base_residual_changes_sign_across_a_bracket_and_the_shots_meet_the_top_conditions(dense_top_scan):
    _grid, brackets = dense_top_scan
    near, far = brackets[0]
    assert near.reached and near.sign != far.sign
    # the shot starts on the top conditions: its first point satisfies eqs. 36-38 exactly
    y0 = near.sol.sol(0.0)
    nu_t = M29.nu_c / (1 + math.exp(-y0[0]))
    res = boundary.top_residuals(M29, nu_t, math.exp(y0[4]), y0[1], y0[3])
    assert max(abs(x) for x in res) < 1e-9  # rounding of the logistic and log transforms
    assert y0[5] == pytest.approx(M29.holdup)


def test_negative_control_no_state_among_dilute_runaways():
    # every top in [0.3, 0.5] at e_n = 0.7, 29° dilutes into a gas before the hold-up is spent:
    # no bracket, nothing reported (the scan does not invent states)
    found, n_br, _ = scan_states(M29, n_scan=5, nu_t_range=(0.3, 0.5))
    assert found == [] and n_br == 0
    shot = top_down_shot(M29, 0.4)
    assert not shot.reached and shot.residual == math.inf and "dilute runaway" in shot.stopped


@pytest.mark.parametrize("kwargs, field", [({"nu_t_range": (0.5, 0.2)}, "nu_t_range"),
                                           ({"n_scan": 2}, "n_scan")])
def test_bad_scan_input_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        scan(M29, **kwargs)
    with pytest.raises(ValueError, match="nu_t must satisfy"):
        top_down_shot(M29, 0.7)


@pytest.mark.parametrize("args, needle", [(["--route", "bvp", "--states-scan", "2"], "--states-scan"),
                                          (["--route", "fipy", "--all-states"], "bvp route")])
def test_cli_refuses_bad_state_options(args, needle):
    p = subprocess.run([sys.executable, "-m", "harness.cli", "solve", "--en", "0.7", "--theta", "29", *args, "--json"],
                       capture_output=True, text=True)
    assert p.returncode == 2
    out = json.loads(p.stdout)
    assert out["status"] == "invalid_input" and needle in out["message"]


@pytest.mark.slow
def test_bvp_reports_both_states_at_en07_theta29_printed_top():
    p = subprocess.run([sys.executable, "-m", "harness.cli", "solve", "--route", "bvp", "--en", "0.7", "--theta", "29",
                        "--all-states", "--json"], capture_output=True, text=True, timeout=1800)
    out = json.loads(p.stdout)
    assert out["status"] == "ok" and out["n_solutions"] == 2 and out["unique"] is False
    hs = sorted(s["h"] for s in out["solutions"])
    assert hs[1] - hs[0] > 10.0  # two different states, not one found twice
    assert out["solutions"][0]["found_by"].startswith("route")
    assert out["h"] == out["solutions"][0]["h"]  # the top-level answer stays the route's


def test_report_section_names_the_non_unique_cases_and_says_when_the_table_is_missing(tmp_path):
    from validation import sections

    title, body = sections.bvp_states(tmp_path, tmp_path / "absent.csv")
    assert "absent.csv" in body and "<table" not in body  # a missing table says so, no empty table
    csv = tmp_path / "bvp_states.csv"
    csv.write_text("top,en,theta,map_status,map_h,n_states,verdict,h,nu_max,nu_t,brackets,polished,wall_s\r\n"
                   "printed,0.7,29.0,ok,44.44,2,non-unique,44.44;66.57,0.386;0.167,0.241;0.00688,2,2,90\r\n"
                   "printed,0.5,24.0,no_steady_state,,0,none found,,,,0,0,60\r\n")
    title, body = sections.bvp_states(tmp_path, csv)
    assert "printed, e_n = 0.7, θ = 29°: h = 44.44, 66.57" in body
    assert "non-unique 1" in body and "none found 1" in body
    assert (tmp_path / "bvp_states.csv").exists()
