"""Sharp-interface base values (`harness.boundary_values`) against exact answers and the balances.

Units d = ρ_p = g = 1.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.boundary_values import base_values
from harness.cg.averaging import CGAccumulator
from harness.cg.fields import CGSpec
from validation import dataset

from test_coarse_grain import M1, contacts, make

ROOT = Path(__file__).resolve().parents[1] / "validation" / "results"


def _snapshots(seed=0, n=6):
    """Flowing spheres in a prescribed shear flow over glued ones, with prescribed base contact
    forces: each snapshot's base drag, load, slip work and fluctuation power known exactly."""
    rng = np.random.default_rng(seed)
    box = (8.0, 8.0, 30.0)
    out, exact = [], []
    for k in range(n):
        base = np.array([[x + 0.5, y + 0.5, 0.5] for x in range(0, 8, 2) for y in range(0, 8, 2)])
        flow = np.column_stack([rng.uniform(0, 8, 40), rng.uniform(0, 8, 40), rng.uniform(2.5, 8.0, 40)])
        for i in range(4):  # the four in contact sit on base spheres 0, 5, 10, 15 (centre distance d)
            off = np.array([0.3, -0.1 * i, 0.0])
            off[2] = math.sqrt(1.0 - off[0] ** 2 - off[1] ** 2)
            flow[i] = base[5 * i] + off
        vel = np.column_stack([0.8 * flow[:, 2] + rng.normal(0, 0.1, 40), rng.normal(0, 0.1, 40),
                               rng.normal(0, 0.1, 40)])
        rows, F, V = [], [], []
        # (the other flowing spheres may overlap: the CG does not care, the snapshot check reads contacts)
        for i in range(4):  # four base contacts on the four lowest flowing spheres
            j, b = i, 5 * i
            c = base[b] + 0.5 * (flow[j] - base[b]) / np.linalg.norm(flow[j] - base[b])
            f = np.array([-0.6 - 0.1 * k, 0.05 * i, 2.0 + 0.2 * i])
            rows.append((j, 40 + b, f, c, [0, 0, 0]))
            F.append(f)
            V.append(vel[j])
        F, V = np.array(F), np.array(V)
        A = box[0] * box[1]
        exact.append({"base_drag": -F[:, 0].sum() / A, "base_load": F[:, 2].sum() / A,
                      "base_slip_power": -(F[:, 0] * V[:, 0]).sum() / A,
                      "base_fluct_power": (F[:, 1] * V[:, 1] + F[:, 2] * V[:, 2]).sum() / A,
                      "base_power": -(F * V).sum() / A})
        out.append(make(np.vstack([flow, base]), vel=np.vstack([vel, np.zeros((16, 3))]),
                        fixed=[False] * 40 + [True] * 16, box=box, contacts=contacts(rows)))
    return out, exact


@pytest.mark.parametrize("w", [1.0, 0.5, 0.25, 0.1])
def test_sharp_values_equal_the_exact_ones_at_every_width(w):
    snaps, exact = _snapshots()
    acc = CGAccumulator(CGSpec(w=w, points=600, z_range=(-4.0, 14.0)))
    for s in snaps:
        acc.add(s)
    b = base_values({"w1": acc.frame()}, theta_deg=26.0)
    mean = {k: np.mean([e[k] for e in exact]) for k in exact[0]}
    assert b["s_b"] == pytest.approx(mean["base_drag"], rel=1e-12)
    assert b["szz_b"] == pytest.approx(mean["base_load"], rel=1e-12)
    assert b["Q_b_base"] == pytest.approx(mean["base_fluct_power"], rel=1e-12)
    assert b["u_b_work"] == pytest.approx(mean["base_slip_power"] / mean["base_drag"], rel=1e-12)
    # slip work − base dissipation = Q_b (eq. 40's structure), exactly in the means
    assert b["energy_balance_residual"] == pytest.approx(0.0, abs=1e-12)
    # the kernel field at z_b is not the sharp value: at w = 1 the CG's s(z_b) misses base force
    # above z_b (a check that the test distinguishes the two)
    if w == 1.0:
        assert abs(b["s_b_cg_w1"] - b["s_b"]) > 0.05 * b["s_b"]


def test_an_entry_without_base_powers_says_so():
    p = pd.DataFrame({"z": [0.0, 1.0, 2.0], "nu": [0.1, 0.5, 0.1], "vx": [0.0, 1.0, 2.0]})
    p.attrs.update(base_drag=1.0, base_drag_se=0.1, base_power=0.5, base_power_se=0.05)
    b = base_values({"w1": p}, theta_deg=26.0)
    assert math.isnan(b["u_b"]) and math.isnan(b["u_b_work"]) and "not measured" in b["u_b_source"]


def test_the_handoff_takes_the_smallest_width_with_the_last_halvings_change_as_error():
    z = np.linspace(0.0, 5.0, 51)
    prof = {name: pd.DataFrame({"z": z, "nu": 0.5 + 0 * z, "vx": v + 0 * z, "vx_se": 0.01 + 0 * z,
                                "Qz": q + 0 * z, "T": 0.3 + 0 * z})
            for name, v, q in (("w1", 1.7, 1.0), ("w025", 1.07, 0.49), ("w01", 1.10, 0.43))}
    prof["w1"].attrs.update(base_drag=1.0, base_drag_se=0.01)
    b = base_values(prof, theta_deg=26.0)
    assert b["u_b"] == pytest.approx(1.10) and b["u_b_se"] == pytest.approx(math.hypot(0.03, 0.01))
    assert b["Q_b"] == pytest.approx(0.43) and b["Q_b_se"] == pytest.approx(0.06)
    assert b["u_b_source"].startswith("sharp")


def _committed_paper():
    for d in sorted((ROOT / "dem_paper").glob("*/*")):
        if (d / "profiles_w1.csv").exists():
            yield d


@pytest.mark.parametrize("entry", list(_committed_paper()), ids=lambda d: f"{d.parent.name}/{d.name}")
def test_committed_basal_traction_carries_the_weight(entry):
    """The boundary drag and load of every committed paper-level entry against the momentum
    balance: sin θ and cos θ times the flowing mass per area (∫ ν dz of the w = 1 profile,
    = n m / A): in a steady flow the boundary (base, and sidewalls where there are any: their
    contacts are in the sums too) carries the whole weight.

    Tolerance max(2 %, 3 s.e.): measured over the 19 committed entries at every level the
    deviations are -2.3 … +2.4 s.e. (rms 1.0); the blocking s.e. of a series correlated over a
    sizeable fraction of its window is 10–30 % low (README, averaging windows), and over eleven
    paper entries a 2 s.e. bound would fail one by chance in four sweeps out of ten."""
    import json

    prov = json.loads((entry / "provenance.json").read_text())
    theta = float(prov["effective_scenario"]["theta"])
    profiles = dataset.read_profiles(entry)
    b = base_values(profiles, theta)
    tol = max(0.02 * b["s_b_momentum"], 3 * b["s_b_se"])
    assert abs(b["s_b"] - b["s_b_momentum"]) <= tol, (b["s_b"], b["s_b_momentum"], b["s_b_se"])
    if math.isfinite(b["szz_b"]):
        assert abs(b["szz_b"] - b["szz_b_momentum"]) <= max(0.02 * b["szz_b_momentum"], 3 * b["szz_b_se"])
    # negative control: the w = 1 kernel shear stress at z_b misses it by far more than that
    if not prov["effective_scenario"].get("sidewalls"):
        assert abs(b["s_b_cg_w1"] - b["s_b_momentum"]) > 2 * tol


def test_no_named_set_of_the_data_set_is_a_copy_of_a_main_entry():
    """A window kept as an earlier set is another window of the flow, never a copy of the main
    entry (a copy would pass as a perfect repeat); and the catalog lists each set's entry once."""
    from validation.dataset import VARIANTS_DIR, catalog, list_entries, load_entry

    sets = [p for p in sorted((ROOT / VARIANTS_DIR).glob("*")) if p.is_dir()]
    assert sets
    for root in sets:
        for fid, eng, sid in list_entries(root):
            v, main = load_entry(root, fid, eng, sid), load_entry(ROOT, fid, eng, sid)
            if v is None or main is None:
                continue
            assert v.key != main.key, f"{root.name}/{fid}/{eng}/{sid} is the main entry's copy"
            if (v.path / "profiles_w1.csv").exists() and (main.path / "profiles_w1.csv").exists():
                assert (v.path / "profiles_w1.csv").read_bytes() != (main.path / "profiles_w1.csv").read_bytes()
    rows = catalog(ROOT)["rows"]
    keys = [(r["set"], r["level"], r["engine"], r["scenario"]) for r in rows]
    assert len(keys) == len(set(keys))


#: A known defect, kept visible (strict: the mark fails once the entry passes): the ~210 (d/g)^½
#: window of en0.7-th28 averaged again from its own steady end state misses the weight it carries
#: by 6–7 % in the core (s and σ_zz alike, 4.5 and 4.2 s.e., at z ≈ 5.8 d; its KE window is
#: "drifting"), where its 500 (d/g)^½ window before it (set earlier_window) met it at 3.5 s.e.
#: Not explained yet: both stresses low at once is not the noise of one field.
KNOWN_UNBALANCED = {"lammps/en0.7-th28": "re-averaged window misses the core weight by 6-7 % (4.5 s.e.); "
                                         "unexplained, see the comment above"}


def _balance_params():
    for d in _committed_paper():
        tag = f"{d.parent.name}/{d.name}"
        marks = [pytest.mark.xfail(reason=KNOWN_UNBALANCED[tag], strict=True)] if tag in KNOWN_UNBALANCED else []
        yield pytest.param(d, id=tag, marks=marks)


@pytest.mark.parametrize("entry", list(_balance_params()))
def test_committed_stress_profiles_obey_the_momentum_balance(entry):
    """In a steady periodic chute the CG stresses of the core obey eqs. 18–19 point by point:
    s(z) = sin θ ∫_z^∞ ν dz and σ_zz(z) = cos θ ∫_z^∞ ν dz (w = 1 d profile; the kernel form of
    the balance is exact for a time mean without acceleration). Tolerance per point max(2 %, 4 s.e.):
    measured over the ten committed periodic paper entries the worst core point lies at 3.5 s.e.
    (5.4 %, en0.5-th28 and en0.7-th28), the expected maximum of ~10 independent kernel widths of
    noise whose blocking s.e. run 10–30 % low. A sign flip fails (the control below); a weight
    error of a few per cent would not be seen at this tolerance (the base-drag test is tighter)."""
    import json

    from harness.dem.regions import core_mask, free_surface

    prov = json.loads((entry / "provenance.json").read_text())
    e = prov["effective_scenario"]
    if e.get("sidewalls"):
        pytest.skip("with sidewalls the walls take part of the weight (eq. 19's wall term)")
    p = dataset.read_profiles(entry)["w1"]
    z, nu = p["z"].to_numpy(), np.nan_to_num(p["nu"].to_numpy())
    th = math.radians(float(e["theta"]))
    above = np.array([np.trapezoid(nu[z >= zz], z[z >= zz]) for zz in z])
    m = core_mask(z, free_surface(z, nu))
    for col, trig, tag in (("s", math.sin(th), "s"), ("szz", math.cos(th), "szz")):
        got, se = p[col].to_numpy()[m], p[f"{col}_se"].to_numpy()[m]
        want = trig * above[m]
        tol = np.maximum(0.02 * np.abs(want), 4 * se)
        assert np.all(np.abs(got - want) <= tol), (tag, float(np.max(np.abs(got - want) / se)))
        assert not np.all(np.abs(-got - want) <= tol)  # negative control: the sign matters
