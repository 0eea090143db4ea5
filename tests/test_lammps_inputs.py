"""LAMMPS input generation and dump conversion, without the binary (harness.dem.lammps).

Units d = rho_p = g = 1 (m = pi/6). Each effect of a scenario must appear in the generated input
when called for and be absent otherwise; the contact mapping is checked against the textbook
formulas written out here, not against our own functions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.dem.contact import ContactParameters
from harness.dem.lammps import dump, inputs
from harness.scenarios import Scenario
from harness.snapshot import load_snapshot, write_snapshot

M = math.pi / 6.0


def scene(**kw) -> Scenario:
    base = dict(id="t", en=0.5, theta=26.0, lx=5.0, ly=5.0, lz=30.0, n_flowing=200, n_base=22, kn=1e4)
    base.update(kw)
    return Scenario(**base)


def model(sc: Scenario) -> str:
    c = ContactParameters.from_restitution(sc.en, sc.kn, sc.mu, sc.mu_wall)
    return inputs.model_block(sc, inputs.LammpsContact.from_yade(c))


def segment(sc: Scenario, **ctl) -> str:
    c = ContactParameters.from_restitution(sc.en, sc.kn, sc.mu, sc.mu_wall)
    control = dict(action="build", t_end=1.0, theta_deg=0.0, log_dt=0.1)
    control.update(ctl)
    paths = dict(data="init.data", energy_csv="e.csv", restart_out="o.restart", end_json="end.json", dump_dir="d")
    return inputs.segment_input(sc, inputs.LammpsContact.from_yade(c), control, paths)


def test_friction_effect():
    on, off = model(scene(mu=0.45)), model(scene(mu=0.0))
    assert "gran/hooke/history" in on and "nve/sphere" in on and " 0.45 1 limit_damping" in on
    assert "gran/hooke/history" not in off and "nve/sphere" not in off
    assert "pair_style gran/hooke " in off and "fix integrate flow nve " in off
    assert "limit_damping" in off  # the normal law is clipped in both cases


def test_bumpy_base_effect():
    on, off = scene(n_base=22), scene(n_base=0)
    assert "group base type 2" in model(on) and "exclude type 2 2" in model(on)
    assert "group base" not in model(off) and "exclude" not in model(off)
    assert "2 atom types" in inputs.data_file(on) and "1 atom types" in inputs.data_file(off)
    # the base is never integrated: the only integrator acts on the flowing group
    assert "fix integrate flow" in model(on) and "freeze" not in model(on)


def test_sidewalls_effect():
    on, off = scene(sidewalls=True, ly=6.0), scene()
    assert "boundary p f f" in segment(on) and "yplane 0.0 6.0" in model(on)
    assert "boundary p p f" in segment(off) and "yplane" not in model(off)
    assert "(y<0.0)" in model(on) and "(y<0.0)" not in model(off)  # escape through a wall


def test_stresses_effect():
    on, off = scene(stresses=True), scene(stresses=False)
    assert "pair/local" in model(on) and " contacts" in model(on)
    assert "pair/local" not in model(off) and " contacts" not in model(off)
    s_on = segment(on, snapshot_dir="snaps", snapshot_dt=0.5)
    s_off = segment(off, snapshot_dir="snaps", snapshot_dt=0.5)
    assert "dump snapC all local" in s_on and "f_floor[1]" in s_on
    assert "dump snapC" not in s_off and "f_floor" not in s_off and "dump snapA" in s_off


def test_segment_build_continue_stop_and_gravity():
    sc = scene()
    b = segment(sc, stop_ke=1e-3, min_t=1.0)
    assert "read_data init.data" in b and "\nread_restart" not in b and "fix kestop" in b
    c = segment(sc, action="continue", load="ck.restart", theta_deg=26.0)
    assert "read_restart ck.restart" in c and "read_data" not in c and "kestop" not in c
    th = math.radians(26.0)
    assert f"vector {math.sin(th)!r} 0.0 {-math.cos(th)!r}" in c
    assert "dump" not in c  # snapshots only when the control asks for them


def test_mapping_matches_textbook_damping():
    """Unclipped calibration: gamma_n per unit reduced mass = 2 w0 (-ln e)/sqrt(pi^2 + ln^2 e)
    (lammps_notes.md), w0^2 = k_n/(m/2); tangential 2/7 of normal for both stiffness and damping."""
    c = ContactParameters.from_restitution(0.5, 2e5, 0.45, clipped=False)
    lc = inputs.LammpsContact.from_yade(c)
    kn = 2e5 * M
    w0 = math.sqrt(kn / (M / 2))
    expect = 2 * w0 * math.log(2) / math.sqrt(math.pi**2 + math.log(2) ** 2)
    assert lc.gamma_n == pytest.approx(expect, rel=1e-9)
    assert lc.kt / lc.kn == pytest.approx(2 / 7) and lc.gamma_t / lc.gamma_n == pytest.approx(2 / 7)


def test_wall_damping_reproduces_clipped_base_restitution():
    """The unclipped wall oscillator (m_eff = m) must give YADE's clipped particle-fixed
    restitution e = exp(-b/w (pi - atan(2bw/(w^2 - b^2)))) with b = c_n/(2m) (Schwager & Poschel)."""
    c = ContactParameters.from_restitution(0.6, 2e4, 0.45)
    lc = inputs.LammpsContact.from_yade(c)
    k = c.kn
    b = c.gn / (2 * M)
    w = math.sqrt(k / M - b * b)
    e_yade = math.exp(-b / w * (math.pi - math.atan2(2 * b * w, w * w - b * b)))
    bw = lc.wall_gamma_n / 2  # per-unit-mass damping: beta = gamma/2
    ww = math.sqrt(k / M - bw * bw)
    assert math.exp(-bw * math.pi / ww) == pytest.approx(e_yade, rel=1e-9)


def test_initial_state_fits_the_cell():
    sc = scene(n_flowing=300)
    st = inputs.initial_state(sc)
    assert st["pos"].shape == (300, 3) and st["base_pos"].shape == (22, 3)
    assert np.all(st["pos"][:, 2] > 1.0) and np.all(st["pos"][:, 2] < sc.lz - 2.0)
    # base spheres do not overlap by more than the relaxation's tolerance (1e-3 d)
    xy = st["base_pos"][:, :2]
    d = xy[:, None] - xy[None]
    d -= np.array([sc.lx, sc.ly]) * np.round(d / np.array([sc.lx, sc.ly]))
    r = np.sqrt((d**2).sum(-1)) + np.eye(len(xy)) * 10
    assert r.min() > 1.0 - 2e-3


def _write_dump(path, step, header, rows, bounds=((0, 5), (0, 5), (-1, 29)), kind="ATOMS"):
    lines = ["ITEM: TIMESTEP", str(step), f"ITEM: NUMBER OF {'ATOMS' if kind == 'ATOMS' else 'ENTRIES'}",
             str(len(rows)), "ITEM: BOX BOUNDS pp pp ff"]
    lines += [f"{a} {b}" for a, b in bounds]
    lines += [f"ITEM: {kind} " + " ".join(header)]
    lines += [" ".join(repr(float(v)) for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")


def test_dump_conversion_across_the_periodic_boundary(tmp_path):
    """Two spheres touching across x = 0/5: shift, contact point, force sign and the attractive
    clipping; plus a floor contact. The snapshot must pass the format's validation."""
    sc = scene(n_base=0, n_flowing=3)
    cols = inputs.atom_dump_columns(sc)
    # atom 1 at x = 0.1, atom 2 at x = 4.2 (image at -0.8): distance 0.9, overlap 0.1
    r = [[1, 1, 0.1, 2.0, 3.0, 0, 0, 0, 0, 0, 0, 0.5, M] + [0] * 7,
         [2, 1, 4.2, 2.0, 3.0, 0, 0, 0, 0, 0, 0, 0.5, M] + [0] * 7,
         [3, 1, 2.5, 2.5, 0.49, 0, 0, 0, 0, 0, 0, 0.5, M] + [1, 0.1, 0.0, 5.0, 2.5, 2.5, 0.0]]
    _write_dump(tmp_path / "atoms.10.dump", 10, cols, r)
    # pair/local: normal force ON atom 1 FROM atom 2 points +x (away from the image at -0.8)
    crow = [[1, 2, 0.9, 7.0, 0.0, 0.0, 0.0, 0.0, 0.3],
            [2, 1, 0.9, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]]  # duplicate seen from atom 2: dropped
    _write_dump(tmp_path / "contacts.10.dump", 10, inputs.CONTACT_DUMP_COLUMNS, crow, kind="ENTRIES")
    kw = dict(dt=0.01, t0=1.0, step0=0, box=(5.0, 5.0, 29.0), periodic=(True, True, False), theta_deg=26.0,
              meta={"engine": "lammps"}, walls=("floor",))
    names = dump.convert_dumps(tmp_path, tmp_path / "snaps", 4, step_after=0, **kw)
    assert names == ["snap_000004.npz"]
    s = load_snapshot(tmp_path / "snaps" / names[0])
    assert s.time == pytest.approx(1.1)
    assert s.n_contacts == 2
    k = int(np.flatnonzero(s.id2 >= 0)[0])
    assert (s.id1[k], s.id2[k]) == (0, 1)
    np.testing.assert_allclose(s.shift[k], [-5.0, 0, 0])
    np.testing.assert_allclose(s.force[k], [7.0, 0.0, 0.3])
    np.testing.assert_allclose(s.contact_point[k], [0.1 - 0.45, 2.0, 3.0])  # middle of the overlap
    w = int(np.flatnonzero(s.id2 == -1)[0])
    assert s.id1[w] == 2 and s.force[w][2] == pytest.approx(5.0)
    assert not list(tmp_path.glob("*.dump"))  # converted dumps are removed


def test_attractive_normal_force_is_dropped():
    pos = np.array([[0.0, 0, 0], [0.95, 0, 0]])
    rad = np.array([0.5, 0.5])
    f, cp, sh = dump.pair_contacts(pos, rad, np.array([0]), np.array([1]), np.array([[2.0, 0, 0]]),
                                   np.array([[0, 0.1, 0]]), np.array([5.0, 5, 5]), np.array([True, True, False]))
    np.testing.assert_allclose(f[0], [0, 0.1, 0])  # +x on atom 0 would pull it towards atom 1
    np.testing.assert_allclose(sh[0], 0.0)
    write_snapshot  # imported for the format; validated in the conversion test


def test_agreement_table_counts_sigmas():
    """Two synthetic profiles: nu differs by 2 sigma in the core (agree), Q_b by 5 sigma (not)."""
    import pandas as pd

    from harness.dem.agreement import agreement_table

    z = np.linspace(0, 12, 121)
    h = 11.5
    base = {"z": z, "nu": np.full_like(z, 0.55), "vx": z / 10, "T": np.full_like(z, 0.02), "Qz": -0.01 + 0 * z}
    se = {f"{k}_se": np.full_like(z, 0.001) for k in ("nu", "vx", "T", "Qz")}
    fa = pd.DataFrame({**base, **se})
    fb = fa.copy()
    fb["nu"] += 2 * math.sqrt(2) * 0.001
    fb["Qz"] += 5 * math.sqrt(2) * 0.001
    rows = {r["quantity"]: r for r in agreement_table({"yade": fa, "lammps": fb}, {"yade": h, "lammps": h})}
    # difference = first minus second engine in alphabetical order: lammps - yade
    assert rows["nu_core"]["z"] == pytest.approx(2.0) and rows["nu_core"]["agree"]
    assert rows["Q_b"]["z"] == pytest.approx(5.0) and not rows["Q_b"]["agree"]
    assert rows["u_b"]["lammps"] == pytest.approx(0.15) and rows["u_core"]["z"] == pytest.approx(0.0)


def test_agreement_table_compares_flow_heights_with_a_level_crossing_error():
    """h where nu falls to half its core value; its se = se_nu / |dnu/dz| at h (+ grid dz/sqrt 12).
    Two tanh surfaces 0.1 d apart with se_nu = 0.005: slope at h = 0.55 / (2 * 0.5) = 0.55 per d,
    se_h = hypot(0.005 / 0.55, 0.01 / sqrt 12) = 0.0095 each, so the shift is 7.4 sigma."""
    import pandas as pd

    from harness.dem.agreement import agreement_table
    from harness.dem.regions import free_surface

    z = np.linspace(0, 20, 2001)

    def frame(h0):
        nu = 0.275 * (1 - np.tanh((z - h0) / 0.5))
        cols = {"z": z, "nu": nu, "vx": z / 10, "T": np.full_like(z, 0.02), "Qz": 0 * z}
        return pd.DataFrame({**cols, **{f"{k}_se": np.full_like(z, 0.005) for k in ("nu", "vx", "T", "Qz")}})

    fa, fb = frame(15.0), frame(15.1)
    hs = {"lammps": free_surface(z, fa["nu"].to_numpy()), "yade": free_surface(z, fb["nu"].to_numpy())}
    row = {r["quantity"]: r for r in agreement_table({"lammps": fa, "yade": fb}, hs)}["h"]
    se = math.hypot(0.005 / 0.55, 0.01 / math.sqrt(12))
    assert row["lammps_se"] == pytest.approx(se, rel=0.02)
    assert row["difference"] == pytest.approx(-0.1, abs=0.011)
    assert abs(row["z"]) == pytest.approx(0.1 / (math.sqrt(2) * se), rel=0.12) and not row["agree"]


def test_cost_table_rates_the_steady_segments_at_the_final_thread_count():
    # A run resumed with 2 threads after 1-thread segments: the averaging rate is the median of
    # its 2-thread averaging segments only (flow-phase and 1-thread segments excluded); a run whose
    # segments record no thread count uses all its averaging segments.
    from harness.dem.agreement import cost_table

    seg = lambda ph, sps, th="absent": {"phase": ph, "steps_per_s": sps, **({} if th == "absent" else {"threads": th})}
    yade = {"steps": 10, "wall_s": 1.0, "steps_per_s": 10.0, "ranks": 2,
            "segments": [seg("flow", 900.0, 2), seg("average", 130.0, None), seg("average", 140.0, 1),
                         seg("average", 300.0, 2), seg("average", 410.0, 2), seg("average", 350.0, 2)]}
    lammps = {"steps": 10, "wall_s": 1.0, "steps_per_s": 10.0, "ranks": 1,
              "segments": [seg("flow", 5.0), seg("average", 2000.0), seg("average", 2400.0)]}
    rows = {r["engine"]: r for r in cost_table({"yade": yade, "lammps": lammps})}
    assert rows["yade"]["avg_steps_per_s"] == 350.0 and rows["yade"]["avg_segments"] == 3
    assert rows["lammps"]["avg_steps_per_s"] == 2200.0 and rows["lammps"]["avg_segments"] == 2
    assert cost_table({"yade": {"steps": 1}})[0]["avg_steps_per_s"] is None
