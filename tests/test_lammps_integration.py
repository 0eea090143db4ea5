"""Real LAMMPS (``lmp``) at the smoke level: collisions, a chute that flows, valid snapshots.

Units d = rho_p = g = 1. Skipped with a reason when ``lmp`` is not on PATH
(``sudo apt-get install -y lammps``). Serial runs only (one rank). About 60 s in the default
run on this busy machine; the phase-averaged and YADE-paired calibrations and the engine
comparison are ``slow`` (``pytest -m slow tests/test_lammps_integration.py``).
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from harness import scenarios as _scenarios
from harness.coarse_grain import CGSpec, coarse_grain_snapshot
from harness.dem.contact import ContactParameters
from harness.snapshot import load_snapshot

lammps = pytest.mark.skipif(shutil.which("lmp") is None, reason="LAMMPS (lmp) not on PATH: apt-get install lammps")


@lammps
@pytest.mark.parametrize("kind", ["pp", "pb"])
@pytest.mark.parametrize("en", [0.5, 0.7])
def test_collision_restitution_within_one_percent(kind, en):
    """Measured e_n and t_c in LAMMPS vs YADE's clipped law with the same pair k_n, c_n
    (reduced mass m/2 for pp, m for the un-integrated base). At a tenth of the production time
    step the time-integration error is < 0.1 %, so 1 % tests the mapping, not the integrator.
    (At the production step t_c/50 the measured values scatter by up to 1.4 % with the phase of
    the touch relative to the step grid: see lammps_calibration.json.)"""
    from harness.dem.lammps.calibrate import measure

    c = ContactParameters.from_restitution(en, 1e4, 0.45)
    pred = c.predicted()
    ref = "pp" if kind == "pp" else "pb"
    m = measure(replace(c, dt=c.dt / 10), kind)
    assert m["en"] == pytest.approx(pred[f"en_{ref}"], rel=0.01)
    assert m["tc"] == pytest.approx(pred[f"tc_{ref}"], rel=0.01)


@lammps
@pytest.mark.parametrize("kind", ["pp", "pb"])
@pytest.mark.slow
def test_phase_averaged_restitution_at_the_production_step(kind):
    """At the runs' time step t_c/50, averaged over touch phases (as collisions in a flow are):
    e_n within 1 % of YADE's clipped law (measured here: -0.5 % pp, -0.2 % pb at e_n = 0.5)."""
    from harness.dem.lammps.calibrate import phase_averaged

    c = ContactParameters.from_restitution(0.5, 1e4, 0.45)
    ref = "pp" if kind == "pp" else "pb"
    m = phase_averaged(c, kind)
    assert m["en"] == pytest.approx(c.predicted()[f"en_{ref}"], rel=0.01)
    assert m["tc"] == pytest.approx(c.predicted()[f"tc_{ref}"], rel=0.01)


@lammps
@pytest.mark.yade
@pytest.mark.skipif(shutil.which("yade") is None, reason="yade not on PATH")
@pytest.mark.slow
def test_lammps_reproduces_yades_measured_collisions():
    """Paired with real YADE: the same collision geometry (harness.dem.yade.calibration) in both
    engines. Same contact law, same time step, and both integrators use the half-step velocity in
    the dashpot, so they agree to rounding; 0.1 % leaves room for a one-ulp different touch
    test. YADE's base collision touches exactly on a step (a tie): compare with the LAMMPS
    outcome on YADE's side of the tie (gap x (1 - 1e-6))."""
    from harness.dem.lammps.calibrate import yade_pairing
    from harness.dem.yade import calibration

    y = {c["name"]: c for c in calibration.measure((0.5,), 1e4)["cases"]}
    c = ContactParameters.from_restitution(0.5, 1e4, 0.0)
    lp = yade_pairing(c)
    assert lp["en_pp"] == pytest.approx(y["en0.5-pp"]["en"], rel=1e-3)
    assert lp["tc_steps_pp"] == pytest.approx(y["en0.5-pp"]["tc"], rel=1e-3)
    assert lp["en_pb_tie"][0] == pytest.approx(y["en0.5-pb"]["en"], rel=1e-3)
    assert lp["tc_steps_pb_tie"][0] == pytest.approx(y["en0.5-pb"]["tc"], rel=1e-3)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    from harness.dem.run import run_scenario
    from harness.dem.lammps import LammpsEngine

    root = tmp_path_factory.mktemp("lammps-smoke")
    return root, run_scenario("en0.5-th26", "smoke", root=root, resume=False, engine=LammpsEngine(), progress=False)


@lammps
def test_smoke_chute_flows_and_snapshots_coarse_grain(smoke_run):
    tmp_path, r = smoke_run
    assert r.status in ("ok", "not_steady"), r.message  # the smoke windows are too short to demand steady
    assert r.failure is None  # in particular no "escape"
    assert r.core["u_core"] > 0.3  # flowing: at rest it is 0 (grains sliding at 26 deg reach ~1 by t = 20)
    snaps = sorted((tmp_path / "lammps" / "en0.5-th26" / "smoke" / "snapshots").glob("snap_*.npz"))
    assert len(snaps) >= 4
    s = load_snapshot(snaps[-1])
    assert s.n_contacts > 0
    assert np.all(s.pos[~s.fixed, 2] > 0) and s.meta.get("engine") == "lammps"
    f = coarse_grain_snapshot(s, CGSpec(w=0.5, points=120))
    assert np.all(np.isfinite(f["nu"])) and 0.45 < np.nanmax(f["nu"]) < 0.7
    # Momentum balance normal to the base: at the bottom of the flow the contact pressure carries
    # the weight of the layer, N m cos(theta)/A (one snapshot: 25 % for the bed's bouncing).
    n = s.n_flowing
    weight = n * math.pi / 6 * math.cos(math.radians(26.0)) / (s.box[0] * s.box[1])
    z = np.linspace(0, s.box[2], 400)
    # averaged over the window's snapshots: one snapshot of this short, still accelerating flow
    # is off by up to 30 % (measured: 4.2, 10.7, 6.0 against 8.2 over the last three)
    szz = np.mean([coarse_grain_snapshot(load_snapshot(p), CGSpec(w=0.5), z)["szz"] for p in snaps], axis=0)
    assert np.max(szz) == pytest.approx(weight, rel=0.25)


@lammps
def test_the_energy_budget_closes_on_the_real_lammps_smoke_run(smoke_run):
    """The fluctuation-energy budget (eq. 20) closes on real LAMMPS snapshots: the balance is an
    identity of every snapshot, so the time mean's residual is the error of the storage estimate;
    3 standard errors of the per-snapshot defect (`harness.energy_budget`). Independently of the
    error bars, the residual is a small part of the production: under 20 % (measured 10.5 %: the
    storage term of this still-accelerating flow is estimated from 6 snapshots over 3 (d/g)^1/2;
    a missing dashpot term or a factor in Gamma shows as tens of %)."""
    from harness.cg.averaging import coarse_grain_series
    from harness.energy_budget import energy_budget

    tmp_path, r = smoke_run
    snaps = sorted((tmp_path / "lammps" / "en0.5-th26" / "smoke" / "snapshots").glob("snap_*.npz"))
    prof = coarse_grain_series(snaps, w=1.0, points=400)
    b = energy_budget(prof)
    assert b["error_model"] == "defect" and b["production"] > 0 and b["dissipation"] > 0
    assert b["integral_closes"] and b["base_closes"], {k: b[k] for k in ("integral_residual", "integral_residual_se",
                                                                        "base_residual", "base_residual_se")}
    assert abs(b["integral_residual"]) < 0.2 * b["production"], b


@lammps
def test_every_flowing_segment_end_is_checked_for_layering(smoke_run, tmp_path):
    """The lifecycle records the layering of each end state LAMMPS wrote, and the record is what
    the post-hoc path (the last checkpoint, read by lmp again) gives: the heights come from the
    engine's own end-state dump, written by the segment beside its restart file, not from the
    lifecycle's bookkeeping."""
    from harness.dem import order
    from harness.dem.lammps import LammpsEngine

    root, r = smoke_run
    run = root / "lammps" / "en0.5-th26" / "smoke"
    st = json.loads((run / "state.json").read_text())
    n_flow = sum(1 for s in st["segments"] if s["phase"] != "settle")
    assert len(st["order"]) == n_flow and r.layering == st["order"][-1]
    t, z = LammpsEngine().checkpoint_heights(run / st["checkpoint"], tmp_path)
    assert t == pytest.approx(st["t"])
    n_flowing = json.loads((run / "provenance.json").read_text())["effective_scenario"]["n_flowing"]
    assert z.size == n_flowing  # every flowing sphere, none of the glued base
    again = order.layering(z)
    assert again.psi == pytest.approx(r.layering["psi"], rel=1e-9)  # one state, dumped twice at %.10g
    assert again.n_core == r.layering["n_core"]
    assert r.status != "ordered"  # a smoke chute at 26 deg is a disordered flow


@lammps
def test_killed_run_resumes_to_the_same_state(smoke_run, tmp_path):
    """A run stopped by its wall-clock limit resumes from its checkpoint (restart + clock in a
    tar): serial LAMMPS is deterministic and the restart keeps the shear history, so the resumed
    run ends in the same state as the uninterrupted one (to rounding of the text dumps)."""
    from harness.dem.run import run_scenario
    from harness.dem.lammps import LammpsEngine

    first = run_scenario("en0.5-th26", "smoke", root=tmp_path, resume=False, engine=LammpsEngine(), progress=False,
                         timeout_s=2.0)
    assert first.status == "failed" and first.failure == "timeout"
    r = run_scenario("en0.5-th26", "smoke", root=tmp_path, resume=True, engine=LammpsEngine(), progress=False)
    ref = smoke_run[1]
    assert r.steps == ref.steps
    assert r.core["nu_core"] == pytest.approx(ref.core["nu_core"], rel=1e-9)
    assert r.core["u_core"] == pytest.approx(ref.core["u_core"], rel=1e-9)


@lammps
@pytest.mark.yade
@pytest.mark.slow
@pytest.mark.skipif(shutil.which("yade") is None, reason="yade not on PATH")
def test_yade_and_lammps_agree_in_core_nu(tmp_path):
    """Same scene, same smoke fidelity, both engines. Tolerance: |nu_L - nu_Y| <= 3 sigma with
    sigma^2 = se_L^2 + se_Y^2 (block standard errors of the core mean), plus 0.01 for the
    different chaotic trajectories of a not yet steady smoke flow (core nu varies by ~0.01
    between seeds at this level)."""
    from harness.dem.run import run_scenario
    from harness.dem.lammps import LammpsEngine

    rl = run_scenario("en0.5-th26", "smoke", root=tmp_path, resume=False, engine=LammpsEngine(), progress=False)
    from harness.dem.yade import YadeEngine

    ry = run_scenario("en0.5-th26", "smoke", root=tmp_path, resume=False, progress=False, engine=YadeEngine())
    assert rl.failure is None and ry.failure is None, (rl.message, ry.message)
    nl, ny = rl.core["nu_core"], ry.core["nu_core"]
    sig = math.hypot(rl.core["nu_core_relse"] * nl, ry.core["nu_core_relse"] * ny)
    assert abs(nl - ny) <= 3 * sig + 0.01, (nl, ny, sig)


# ---------------------------------------------------------------- engine failures say why
from harness.dem import fidelity as _fid  # noqa: E402

#: A few (d/g)^1/2 per phase: every phase and checkpoint in seconds.
TINY = _fid.get("smoke").with_(settle_t_max=2.0, segment_t=1.0, flow_t_min=1.0, flow_t_max=2.0, steady_window=2.0,
                                avg_t_min=1.0, avg_t_max=1.0, log_dt=0.05)


def _wrapper(tmp_path, body: str):
    """An ``lmp`` stand-in: ``body`` runs for segment calls (``-in``); ``-h`` goes to the real lmp."""
    real = shutil.which("lmp") or "/bin/false"
    p = tmp_path / "lmp-wrapper"
    p.write_text(f"#!/bin/sh\ncase \" $* \" in *\" -in \"*) ;; *) exec {real} \"$@\";; esac\n"
                 f"echo call >> {tmp_path}/calls\n{body}\n")
    p.chmod(0o755)
    return str(p)


def _calls(tmp_path) -> int:
    p = tmp_path / "calls"
    return len(p.read_text().splitlines()) if p.exists() else 0


@lammps
def test_two_runs_side_by_side_under_the_default_relative_root(tmp_path, monkeypatch):
    """As a user types it: ``harness run ... --engine lammps`` from the working directory, root
    ``runs`` (relative), two scenes at once (--jobs 2). Both must run, each in its own folder."""
    from harness.dem.executor import RunTask, map_scenarios

    monkeypatch.chdir(tmp_path)
    tasks = [RunTask(s, TINY, root="runs", engine="lammps") for s in ("en0.5-th26", "en0.7-th26")]
    res = map_scenarios(tasks, jobs=2)
    for r, sid in zip(res, ("en0.5-th26", "en0.7-th26")):
        assert r.status in ("ok", "not_steady"), r.message
        assert r.steps > 0 and (tmp_path / "runs" / "lammps" / sid / TINY.name / "energy.csv").exists()


@lammps
def test_a_start_up_failure_is_retried_from_its_checkpoint_and_recorded(tmp_path):
    from harness.dem.run import run_scenario
    from harness.dem.lammps import LammpsEngine

    real = shutil.which("lmp")
    # fails the first segment call the way a broken MPI start-up does (no LAMMPS ERROR, no step)
    exe = _wrapper(tmp_path, f"if [ $(wc -l < {tmp_path}/calls) -eq 1 ]; then\n"
                             "echo '[host:1] ORTE_ERROR_LOG: Data unpack would read past end of buffer'; exit 1; fi\n"
                             f"exec {real} \"$@\"")
    r = run_scenario("en0.5-th26", TINY, root=tmp_path / "runs", engine=LammpsEngine(executable=exe), progress=False)
    assert r.status in ("ok", "not_steady"), r.message
    prov = json.loads((Path(r.result_dir) / "provenance.json").read_text())
    assert len(prov["segment_retries"]) == 1 and "ORTE_ERROR_LOG" in prov["segment_retries"][0]["message"]
    assert prov["segment_retries"][0]["segment"] == "seg_0001"


def test_a_persistent_start_up_failure_is_retried_a_bounded_number_of_times(tmp_path):
    from harness.dem.run import MAX_STARTUP_RETRIES, run_scenario
    from harness.dem.lammps import LammpsEngine

    exe = _wrapper(tmp_path, "echo 'mpirun was unable to launch the specified application'; exit 1")
    r = run_scenario("en0.5-th26", TINY, root=tmp_path / "runs", engine=LammpsEngine(executable=exe), progress=False)
    assert r.status == "failed" and r.failure == "startup", r.message
    assert _calls(tmp_path) == MAX_STARTUP_RETRIES + 1
    assert "unable to launch" in r.message and f"tried {MAX_STARTUP_RETRIES + 1} times" in r.message
    prov = json.loads((Path(r.result_dir) / "provenance.json").read_text())
    assert len(prov["segment_retries"]) == MAX_STARTUP_RETRIES


def test_a_segment_killed_mid_way_is_a_crash_not_a_start_up_failure(tmp_path):
    """An engine killed after it had stepped (its own progress lines show two step counts; the
    energy file may still be buffered) failed in that segment: classified crash, not retried as a
    start-up failure, and the message says it was killed by signal 9."""
    from harness.dem.run import run_scenario
    from harness.dem.lammps import LammpsEngine

    exe = _wrapper(tmp_path, "echo 'EKT-PROGRESS t=0.1 iter=10 sps=100 KE=5 h=9 u=1'\n"
                             "echo 'EKT-PROGRESS t=0.2 iter=20 sps=100 KE=5 h=9 u=1'\nkill -9 $$")
    r = run_scenario("en0.5-th26", TINY, root=tmp_path / "runs", engine=LammpsEngine(executable=exe), progress=False)
    assert r.status == "failed" and r.failure == "crash", r.message
    assert "died mid-way" in r.message and "killed by signal 9" in r.message
    assert _calls(tmp_path) == 1  # not retried


def test_a_segment_killed_after_one_progress_line_is_a_crash(tmp_path):
    """Killed after its first progress line (YADE prints one only after ``progress_s`` of wall time,
    so a kill a few seconds in leaves exactly one): a positive rate on that line means it had made
    steps, so the segment crashed; it is not a start-up failure to retry. A lone setup print
    (sps = 0) is not evidence of a step."""
    from harness.dem.run import run_scenario
    from harness.dem.lammps import LammpsEngine

    exe = _wrapper(tmp_path, "echo 'EKT-PROGRESS t=11.7 iter=25484 sps=2475.4 KE=63.6 h=16.3 u=0.67'\nkill -9 $$")
    r = run_scenario("en0.5-th26", TINY, root=tmp_path / "runs", engine=LammpsEngine(executable=exe), progress=False)
    assert r.status == "failed" and r.failure == "crash", r.message
    assert _calls(tmp_path) == 1  # not retried
    setup_only = tmp_path / "setup_only"
    setup_only.mkdir()
    exe = _wrapper(setup_only, "echo 'EKT-PROGRESS t=0 iter=0 sps=0 KE=5 h=9 u=1'\nkill -9 $$")
    r = run_scenario("en0.5-th26", TINY, root=setup_only / "runs", engine=LammpsEngine(executable=exe), progress=False)
    assert r.failure == "startup", r.message


def test_an_input_error_is_not_retried_and_its_error_line_is_shown(tmp_path):
    from harness.dem.run import run_scenario
    from harness.dem.lammps import LammpsEngine

    exe = _wrapper(tmp_path, "echo 'ERROR: Cannot open file runs/x/init.data: No such file or directory "
                             "(../read_data.cpp:331)'; echo '--- MPI_ABORT was invoked on rank 0'; exit 1")
    r = run_scenario("en0.5-th26", TINY, root=tmp_path / "runs", engine=LammpsEngine(executable=exe), progress=False)
    assert r.status == "failed" and r.failure == "crash", r.message
    assert "ERROR: Cannot open file runs/x/init.data" in r.message and "MPI_ABORT" not in r.message
    assert _calls(tmp_path) == 1  # not retried


@lammps
def test_harness_run_prints_its_predicted_cost_first(tmp_path, capsys):
    from harness.cli import main

    rc = main(["run", "en0.7-th26", "--fidelity", "paper", "--engine", "lammps", "--timeout", "0",
               "--root", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and "timeout" in err  # stopped before its first segment
    first = err.splitlines()[0]
    assert first.startswith("[en0.7-th26/paper] predicted ") and "steps of 3630 spheres" in first


@lammps
@pytest.mark.yade
@pytest.mark.skipif(shutil.which("yade") is None, reason="yade not on PATH")
@pytest.mark.parametrize("sid", ["en0.5-th26", pytest.param("en0.5-th26-walls10x22", marks=pytest.mark.slow)])
def test_yade_starts_from_a_lammps_end_state(tmp_path, sid):
    """The engine agreement at steady state starts YADE from LAMMPS's steady particles: the state
    is exported from the LAMMPS restart file and imported by the generated YADE script. After
    the first logged interval (0.05 (d/g)^1/2) YADE's clock continues LAMMPS's, and its kinetic
    energy and flow height are those of the exported state: a freshly built YADE scene would be
    at rest on a loose lattice (KE ~ 8 here, h several d higher). Tolerances: 25 % in KE and
    0.2 d in h, for what one interval changes in this barely settled, collapsing flow (LAMMPS's
    own KE falls ~ 10 % per 0.05 interval at that time)."""
    from harness.dem.run import run_scenario
    from harness.dem.lammps import LammpsEngine
    from harness.dem.yade import YadeEngine

    rl = run_scenario(sid, TINY, root=tmp_path, engine=LammpsEngine(), progress=False)
    assert rl.failure is None, rl.message
    e_l = np.loadtxt(tmp_path / "lammps" / sid / TINY.name / "energy.csv", delimiter=",", skiprows=1)
    ry = run_scenario(sid, TINY, root=tmp_path, engine=YadeEngine(), progress=False,
                      start_from=(sid, TINY.name), start_engine=LammpsEngine())
    assert ry.status in ("ok", "not_steady", "ordered") and ry.failure is None, ry.message  # no escape
    d = tmp_path / "yade" / sid / TINY.name
    e_y = np.loadtxt(d / "energy.csv", delimiter=",", skiprows=1)
    prov = json.loads((d / "provenance.json").read_text())
    t_end_l = json.loads((tmp_path / "lammps" / sid / TINY.name / "state.json").read_text())["t"]
    assert prov["start_from"]["engine"] == "lammps" and prov["start_from"]["t"] == pytest.approx(t_end_l)
    assert e_y[0, 0] == pytest.approx(t_end_l + TINY.log_dt, abs=0.01)
    assert e_y[0, 4] > e_l[-1, 4]  # steps continue LAMMPS's count
    # what LAMMPS exported (the state at its end time)
    st_l = json.loads((tmp_path / "lammps" / sid / TINY.name / "state.json").read_text())
    clock = LammpsEngine().export_state(tmp_path / "lammps" / sid / TINY.name / st_l["checkpoint"],
                                        tmp_path / "x.npz", tmp_path / "xw")
    a = np.load(tmp_path / "x.npz")
    flow = ~a["fixed"]
    ke0 = 0.5 * (math.pi / 6) * float((a["vel"][flow] ** 2).sum())
    h0 = 2 * float(a["pos"][flow, 2].mean()) - 1
    assert clock["t"] == pytest.approx(t_end_l)
    assert e_y[0, 1] == pytest.approx(ke0, rel=0.25)
    assert e_y[0, 2] == pytest.approx(h0, abs=0.2)


@lammps
def test_lammps_imports_an_exported_state_and_keeps_its_clock(tmp_path):
    """LAMMPS imports a state (the ``import`` action writes a data file from it), as it would
    another engine's: here its own end state exported to ``.npz`` (`export_state`). The imported
    run's clock continues the state's (time and step), and its first logged kinetic energy is the
    state's within 25 % (one 0.05 (d/g)^1/2 interval of a barely settled, collapsing flow, as for
    YADE's import above)."""
    from harness.dem.run import StateStart, run_scenario
    from harness.dem.lammps import LammpsEngine

    r1 = run_scenario("en0.5-th26", TINY, root=tmp_path / "a", engine=LammpsEngine(), progress=False)
    assert r1.failure is None, r1.message
    src = tmp_path / "a" / "lammps" / "en0.5-th26" / TINY.name
    st1 = json.loads((src / "state.json").read_text())
    e1 = np.loadtxt(src / "energy.csv", delimiter=",", skiprows=1)
    clock = LammpsEngine().export_state(src / st1["checkpoint"], tmp_path / "x.npz", tmp_path / "xw")
    r = run_scenario("en0.5-th26", TINY, root=tmp_path / "b", engine=LammpsEngine(), progress=False,
                     start_from=StateStart(str(tmp_path / "x.npz"), {"engine": "lammps", "exported": True}))
    assert r.status in ("ok", "not_steady", "ordered") and r.failure is None, r.message
    d = tmp_path / "b" / "lammps" / "en0.5-th26" / TINY.name
    e = np.loadtxt(d / "energy.csv", delimiter=",", skiprows=1)
    prov = json.loads((d / "provenance.json").read_text())
    assert prov["start_from"]["t"] == pytest.approx(clock["t"]) == pytest.approx(st1["t"])
    # the first log line is at the step counter's next multiple of the log interval after the state's
    assert st1["t"] < e[0, 0] <= st1["t"] + TINY.log_dt + 1e-6
    assert e[0, 4] > e1[-1, 4]  # the step counter continues the state's
    assert e[0, 1] == pytest.approx(e1[-1, 1], rel=0.25)


@lammps
def test_a_run_starts_from_a_packing_built_from_a_continuum_profile(tmp_path):
    """`harness.dem.continuum_start`: the glued layer and a packing of a continuum nu(z) moving
    with u(z) and T(z), imported by LAMMPS, tilted from t = 0. The first logged kinetic energy is
    the packing's own within 15 % (one 0.05 (d/g)^1/2 interval; the generated state is a flow,
    not a collapse, so it changes less than a settling state), no sphere escapes, and the
    provenance names the start."""
    from harness import scenarios as sc_mod
    from harness.dem.continuum_start import write_start_state
    from harness.dem.lammps import LammpsEngine
    from harness.dem.run import StateStart, run_scenario

    eff = TINY.apply(sc_mod.get("en0.5-th26"))
    z = np.linspace(1.5, 1.5 + 2.2 * eff.holdup, 60)
    prof = {"z": z, "nu": np.full_like(z, 0.45), "u": 0.5 * (z - 1.5), "T": np.full_like(z, 0.05)}
    path = tmp_path / "start.npz"
    info = write_start_state(eff, prof, path)
    assert info["n_flowing"] == eff.n_flowing and info["min_distance"] >= 1 - 1e-6
    a = np.load(path)
    flow = ~a["fixed"]
    ke0 = 0.5 * (math.pi / 6) * float((a["vel"][flow] ** 2).sum())
    r = run_scenario("en0.5-th26", TINY, root=tmp_path, engine=LammpsEngine(), progress=False,
                     start_from=StateStart(str(path), {"continuum": "synthetic"}))
    assert r.failure is None, r.message
    d = tmp_path / "lammps" / "en0.5-th26" / TINY.name
    e = np.loadtxt(d / "energy.csv", delimiter=",", skiprows=1)
    prov = json.loads((d / "provenance.json").read_text())
    assert prov["start_from"] == {"continuum": "synthetic", "t": 0.0}
    assert e[0, 0] == pytest.approx(TINY.log_dt, abs=0.01)  # tilted flow from t = 0: no settling phase
    assert e[0, 1] == pytest.approx(ke0, rel=0.15)


class _OtherName:
    """The LAMMPS engine under another name (what a cross-engine start looks like to LAMMPS)."""

    def __init__(self, eng):
        self.eng, self.name = eng, "yade"

    def __getattr__(self, k):
        return getattr(self.eng, k)


@lammps
def test_a_committed_entry_continues_the_same_trajectory_as_its_run(tmp_path):
    """A new session has only the committed data set: a run started from an exported entry's
    checkpoint (``--from-dir``) is the run started from the original run directory, step for step
    (serial LAMMPS is deterministic and the checkpoint is the same file)."""
    from harness.dem.run import run_scenario
    from harness.dem.lammps import LammpsEngine
    from validation import dataset

    src = run_scenario("en0.5-th26", TINY, root=tmp_path / "a", engine=LammpsEngine(), progress=False)
    assert src.failure is None, src.message
    entry = dataset.export_run(src.result_dir, tmp_path / "results", log=lambda m: None)
    assert not (entry / "state.json").exists()
    # the base plane, measured at export from the last snapshot and again from the checkpoint
    # (read back by LAMMPS): the glued layer is the same in both, to the last digit
    at_export = json.loads((entry / dataset.BASE_PLANE_FILE).read_text())
    again = dataset.write_base_plane(entry, log=lambda m: None)
    assert at_export["n_glued"] == again["n_glued"] == TINY.apply(_scenarios.get("en0.5-th26")).n_base
    assert at_export["gap_glued"] == pytest.approx(again["gap_glued"], abs=1e-9)
    by_run = run_scenario("en0.7-th26", TINY, root=tmp_path / "a", engine=LammpsEngine(), progress=False,
                          start_from=("en0.5-th26", TINY.name))
    by_entry = run_scenario("en0.7-th26", TINY, root=tmp_path / "b", engine=LammpsEngine(), progress=False,
                            start_from=str(entry))
    assert by_run.failure is None and by_entry.failure is None, (by_run.message, by_entry.message)
    e1 = (tmp_path / "a" / "lammps" / "en0.7-th26" / TINY.name / "energy.csv").read_text()
    e2 = (tmp_path / "b" / "lammps" / "en0.7-th26" / TINY.name / "energy.csv").read_text()
    assert e1 == e2 and len(e1.splitlines()) > 10
    prov = json.loads((tmp_path / "b" / "lammps" / "en0.7-th26" / TINY.name / "provenance.json").read_text())
    assert prov["start_from"]["scenario"] == "en0.5-th26" and prov["start_from"]["t"] == pytest.approx(src_t(entry))


def src_t(entry):
    return json.loads((entry / "provenance.json").read_text())["t_end"]


@lammps
def test_a_finish_request_waits_for_the_steady_test_then_ends_the_averaging(tmp_path, monkeypatch):
    """`harness dem-finish` during a run: asked while the flow is still tested for steadiness, the
    request waits (a flow is never cut short), then ends the averaging at the first segment boundary
    past the level's minimum instead of at its cap: status ok, the message and the provenance say so.
    The tolerance 1e-6 is out of any run's reach, so without the request this run would average to
    its cap of 40 (d/g)^1/2; segments of 2 make the minimum (2) one averaging segment."""
    from harness.dem import fidelity as fid_mod, steady
    from harness.dem.lammps import LammpsEngine
    from harness.dem.run import request_finish, run_scenario

    said = []

    class Operator(LammpsEngine):  # asks once, after the first flowing segment has begun
        def run_segment(self, script, ctl, rdir, *a, **k):
            res = super().run_segment(script, ctl, rdir, *a, **k)
            if not said and ctl.get("theta_deg") and "snapshot_dir" not in ctl:
                said.append(request_finish(rdir, "session ends"))
            return res

    # The smoke flow still accelerates (no run this short is steady): the steady test is taken as passed
    # here, since the claim is the lifecycle's handling of the request, not the flow's steadiness.
    real = steady.steady_verdict
    monkeypatch.setattr(steady, "steady_verdict", lambda *a, **k: replace(real(*a, **k), steady=True))
    fid = fid_mod.get("smoke").with_(avg_t_min=2.0, avg_t_max=40.0, avg_tol=1e-6, segment_t=2.0)
    r = run_scenario("en0.5-th26", fid, root=tmp_path, resume=False, engine=Operator(), progress=False)
    assert "waits" in said[0]
    assert r.status == "ok" and r.t_steady is not None, r.message
    assert r.t_averaged == pytest.approx(2.0, abs=0.01)  # one averaging segment, not the cap of 40
    assert "averaging ended on request after 2 of its cap 40" in r.message and "(reason given: session ends)" in r.message
    prov = json.loads((Path(r.result_dir) / "provenance.json").read_text())
    assert prov["finish_request"]["reason"] == "session ends" and prov["status"] == "ok"
    assert request_finish(r.result_dir).endswith("already finished; nothing to end")
    assert r.converged is False  # tolerance 1e-6: never reached; the JSON says so beside "ok"
    assert r.to_dict()["converged"] is False


@lammps
def test_an_averaging_window_that_drifts_restarts_once_then_is_reported(tmp_path, monkeypatch):
    """The averaging window is tested as a whole before a run ends (`steady.window_verdict`): the
    first drifting window starts the averaging again, a second one ends the run with the verdict in
    its message and provenance. The smoke flow of en0.7-th26-base180 (the 180-sphere base) still accelerates strongly (its
    committed smoke entry: KE +45 % over 3 (d/g)^1/2, against the smoke tolerance of 10 %), so both windows
    drift; the flow phase's steady test is taken as passed, as in the test above, since the claim is
    the lifecycle's handling of a drifting window. Windows of 4 (d/g)^1/2 hold 40 energy samples,
    enough for the test's 8 blocks."""
    from harness.dem import fidelity as fid_mod, steady
    from harness.dem.lammps import LammpsEngine
    from harness.dem.run import run_scenario

    real = steady.steady_verdict
    monkeypatch.setattr(steady, "steady_verdict", lambda *a, **k: replace(real(*a, **k), steady=True))
    fid = fid_mod.get("smoke").with_(avg_t_min=4.0, avg_t_max=4.0, segment_t=2.0)
    r = run_scenario("en0.7-th26-base180", fid, root=tmp_path, resume=False, engine=LammpsEngine(), progress=False)
    assert r.status == "ok", r.message
    prov = json.loads((Path(r.result_dir) / "provenance.json").read_text())
    (restart,) = prov["avg_restarts"]
    assert restart["reason"] == "drift" and restart["window"]["verdict"] == "drifting"
    assert restart["t"] - restart["t_avg0_was"] == pytest.approx(4.0, abs=0.01)
    assert prov["avg_window"]["verdict"] == "drifting"  # the second window drifts too: reported, not restarted
    assert "averaging window drifting" in r.message and "averaging restarted at t =" in r.message
    # at its cap: "ok" with converged saying whether the tolerance was met, and the text agreeing
    assert r.converged in (True, False) and ("capped, not converged" in r.message) == (r.converged is False)
    # what is averaged is the second window only: its 4 (d/g)^1/2, its snapshots (every 0.5) on disk
    assert r.t_averaged == pytest.approx(4.0, abs=0.01) and r.n_snapshots == 8
    assert len(list((Path(r.result_dir) / "snapshots").glob("snap_*.npz"))) == 8


@lammps
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="needs mpirun (Debian openmpi-bin)")
def test_two_mpi_ranks_give_the_one_rank_trajectory(tmp_path):
    """The same scene on 1 and on 2 MPI ranks (LAMMPS's own domain decomposition, ``--ranks 2``):
    the two decompositions add the pair forces in another order, so the trajectories can only
    drift apart by round-off growing at the flow's Lyapunov rate. Over these ~1e4 steps of
    settling and tilted flow it has not reached the energy log's 15 significant digits (measured:
    identical); 1e-3 leaves it room to grow and is still far below the flow's own kinetic-energy
    fluctuations (several per cent), so any difference in the physics would show."""
    import pandas as pd

    from harness.dem.lammps import LammpsEngine
    from harness.dem.run import run_scenario

    logs = {}
    for ranks in (1, 2):
        r = run_scenario("en0.5-th26", TINY, root=tmp_path / str(ranks), resume=False,
                         engine=LammpsEngine(ranks=ranks), progress=False)
        assert r.failure is None, r.message
        d = Path(r.result_dir)
        prov = json.loads((d / "provenance.json").read_text())
        assert prov["engine_threads"] == ranks and {s["threads"] for s in prov["segments"]} == {ranks}
        logs[ranks] = pd.read_csv(d / "energy.csv")
    assert "mpirun -np 2" in (tmp_path / "2" / "lammps" / "en0.5-th26" / TINY.name / "run.log").read_text()
    a, b = logs[1], logs[2]
    assert len(a) == len(b) > 50 and np.array_equal(a["steps"], b["steps"])
    for k in ("KE", "h", "u_mean"):
        scale = np.maximum(np.abs(a[k].to_numpy()), 1e-3 * np.abs(a[k]).max())
        assert np.max(np.abs(a[k].to_numpy() - b[k].to_numpy()) / scale) <= 1e-3, k
