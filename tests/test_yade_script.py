"""Generated YADE scripts (per effect: what is in, what is not), contact mapping and executor —
all without running YADE (the steady-state test: tests/test_steady.py)."""

from __future__ import annotations

import json
import math
import re
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from harness import scenarios as sc_mod
from harness.dem import contact, fidelity
from harness.dem.executor import LocalExecutor, RunTask, map_scenarios
from yade_scripts.generate import generate, parameters

BASE = sc_mod.Scenario(id="t", en=0.6, theta=26.0, lx=5.0, ly=5.0, n_flowing=400, n_base=20)


def script(sc):
    c = contact.ContactParameters.from_restitution(sc.en, sc.kn, sc.mu if sc.mu > 0 else 0.0, sc.mu_wall)
    return generate(sc, "smoke", c)


# ---------------------------------------------------------------- effects
def test_sidewalls_only_with_sidewalls():
    off = script(BASE)
    on = script(BASE.with_(sidewalls=True, ly=6.0))
    for s in (off, on):
        assert "NewtonIntegrator(damping=0.0" in s  # YADE's default damping is 0.2
    assert "MU_WALL" in on and 'material(MU_WALL, "wall")' in on and "over a sidewall" in on
    assert on.count("tiled_box(") == 4  # its definition, the call in retile_long_boxes, the floor, the wall loop
    assert "MU_WALL" not in off and "wall\")" not in off and "over a sidewall" not in off
    assert off.count("tiled_box(") == 3  # its definition, the call in retile_long_boxes, the floor


def test_friction_switches_tangential_terms_and_rotation():
    fr = script(BASE)
    nofr = script(BASE.with_(mu=0.0))
    assert "KT = " in fr and "GT = " in fr and "ks=2 * KT, cs=2 * GT" in fr and "blockedDOFs" not in fr
    assert "ph.cs * vt" in fr  # tangential dashpot added to the snapshot forces
    assert "KT = " not in nofr and "GT = " not in nofr and "ks=0.0, cs=0.0, frictionAngle=0.0" in nofr
    assert 'blockedDOFs = "XYZ"' in nofr and "ph.cs" not in nofr


def test_contact_output_only_with_stresses():
    on = script(BASE)
    off = script(BASE.with_(stresses=False))
    assert "def contacts()" in on and "arrays.update(contacts())" in on
    assert "def contacts()" not in off and "contacts()" not in off and "O.interactions:" not in off.split("def main")[0]


def test_parameters_written_at_top_and_values():
    sc = fidelity.get("smoke").apply(sc_mod.get("en0.5-th26"))
    c = contact.ContactParameters.from_restitution(sc.en, sc.kn, sc.mu, sc.mu_wall)
    text = generate(sc, "smoke", c)
    head = text.split("import json")[0]
    for k in ("EN = 0.5", "THETA_DEG = 26.0", "MU = 0.45", "N_FLOWING = 438", "N_BASE = 16", f"KN = {c.kn!r}"):
        assert k in head, k
    p = parameters(sc, "smoke", c)
    assert p["KT"] == pytest.approx(2 / 7 * p["KN"]) and p["GT"] == pytest.approx(2 / 7 * p["GN"])
    assert p["KN"] == pytest.approx(1e4 * math.pi / 6)  # smoke k_n = 1e4 m g/d, m = pi/6
    # Materials carry twice the pair value (ViscEl takes a1 a2/(a1 + a2)).
    assert "kn=2 * KN, cn=2 * GN" in text


@pytest.mark.skipif(not os.path.exists("/usr/bin/python3"), reason="system python not found")
@pytest.mark.parametrize("variant", [{}, {"sidewalls": True, "ly": 6.0}, {"mu": 0.0}, {"stresses": False}])
def test_generated_script_compiles_on_system_python(tmp_path, variant):
    p = tmp_path / "s.py"
    p.write_text(script(BASE.with_(**variant)))
    subprocess.run(["/usr/bin/python3", "-m", "py_compile", str(p)], check=True)


# ---------------------------------------------------------------- contact parameters
def _clipped_collision(k, g, m, v0=1.0):
    """Integrate m x'' = -(k x + g x')^+ (no tension): restitution and duration, independently of
    the closed form. Tolerances: rtol 1e-10 integration, event location to 1e-12."""

    def rhs(t, y):
        f = k * y[0] + g * y[1]
        return [y[1], -max(f, 0.0) / m]

    def end(t, y):  # force returns to zero with the spheres separating
        return k * y[0] + g * y[1] if t > 1e-9 else 1.0

    end.terminal, end.direction = True, -1
    sol = solve_ivp(rhs, (0, 10 * math.pi / math.sqrt(k / m)), [0.0, v0], events=end, rtol=1e-11, atol=1e-13,
                    max_step=math.sqrt(m / k) / 50)
    return -sol.y_events[0][0][1] / v0, sol.t_events[0][0]


@pytest.mark.parametrize("en", [0.5, 0.6, 0.7, 0.9])
@pytest.mark.parametrize("m_eff", [math.pi / 12, math.pi / 6])
def test_clipped_inversion_against_direct_integration(en, m_eff):
    k = 2e5 * math.pi / 6
    g = contact.gamma_for_restitution(en, k, math.pi / 12)
    e_num, tc_num = _clipped_collision(k, g, m_eff)
    assert contact.restitution(k, g, m_eff) == pytest.approx(e_num, rel=1e-6)
    assert contact.contact_time(k, g, m_eff) == pytest.approx(tc_num, rel=1e-6)
    if m_eff == math.pi / 12:
        assert e_num == pytest.approx(en, rel=1e-6)


def test_clipping_needs_more_damping_than_eq2():
    for en in (0.5, 0.6, 0.7):
        p = contact.ContactParameters.from_restitution(en, 2e5, 0.45)
        # clipping shortens the contact, so more damping is needed for the same e_n
        assert 1.0 < p.textbook_factor < 1.25
        pr = p.predicted()
        assert pr["en_pb"] > en and pr["tc_pb"] > pr["tc_pp"]  # base: reduced mass m, not m/2


# ---------------------------------------------------------------- executor and CLI without YADE
def test_local_executor_keeps_order_and_runs_in_parallel():
    import threading
    import time

    seen = set()

    def fn(task):
        seen.add(threading.get_ident())
        time.sleep(0.2)
        return task.scenario

    tasks = [RunTask(f"s{i}") for i in range(4)]
    assert map_scenarios(tasks, jobs=2, fn=fn) == ["s0", "s1", "s2", "s3"]
    assert len(seen) == 2
    with pytest.raises(ValueError):
        LocalExecutor(0)


def test_invalid_scenario_is_classified_not_raised(tmp_path):
    from harness.dem import run_scenario
    from harness.dem.yade import YadeEngine

    r = run_scenario("no-such-scenario", "smoke", root=str(tmp_path), progress=False, engine=YadeEngine())
    assert r.status == "invalid_input" and "unknown scenario" in r.message
    r2 = run_scenario("en0.5-th26", "no-such-level", root=str(tmp_path), progress=False, engine=YadeEngine())
    assert r2.status == "invalid_input" and "fidelity must be one of" in r2.message


def test_cli_says_what_to_do_without_yade(tmp_path):
    env = dict(os.environ, PATH=str(tmp_path), EKT_YADE="yade-not-installed")
    proc = subprocess.run([sys.executable, "-m", "harness.cli", "run", "en0.5-th26", "--json", "--root",
                           str(tmp_path)], capture_output=True, text=True, env=env)
    assert proc.returncode == 3
    assert "apt-get install yade" in proc.stderr
    assert json.loads(proc.stdout)["status"] == "failed"
    assert shutil.which("yade-not-installed", path=str(tmp_path)) is None


def test_a_scene_holds_exactly_its_wall_block():
    """Generated scripts hold exactly their scene: without sidewalls no wall code at
    all; with them, the lines that differ are the wall blocks and the geometry parameters."""
    import yade_scripts.generate as gen

    off = script(BASE)
    on = script(BASE.with_(sidewalls=True, ly=6.0))
    for word in ("sidewall", "SIDEWALL", "WALL_T", "MU_WALL", "wmat", "np.clip(xy[:, 1]"):
        assert word not in off, word
    walls = {ln for blk in (gen._WALLS, gen._WALL_MATERIAL, gen._ESCAPE_WALLS, *(v[0] for v in gen._LATERAL.values()))
             for ln in blk.splitlines()}
    periodic = {ln for v in gen._LATERAL.values() for ln in v[1].splitlines()}

    def header_or_parameter(ln):  # scenario name, effects list and NAME = value lines differ anyway;
        # the snapshot's periodicity flag is an inline block (checked below)
        return ln.startswith("#") or bool(re.match(r"^[A-Z_0-9]+ = ", ln)) or "periodic=np.array(" in ln

    only_on = {ln for ln in set(on.splitlines()) - set(off.splitlines()) if not header_or_parameter(ln)}
    only_off = {ln for ln in set(off.splitlines()) - set(on.splitlines()) if not header_or_parameter(ln)}
    assert only_on and only_on <= walls, only_on - walls
    assert only_off <= periodic, only_off - periodic
    assert all(ln in on.splitlines() for ln in gen._WALLS.splitlines())
    assert "PERIODIC" not in on and "periodic=np.array([True, False, False])" in on


# ---------------------------------------------------------------- predicted cost
def test_predict_cost_from_committed_rates(tmp_path):
    """steps = simulated time / dt; seconds = steps x spheres / the median committed rate of the
    engine (here one fake committed run: 1e6 particle-steps/s); caps give the upper bound."""
    from harness.dem.cost import predict_cost

    run = tmp_path / "results" / "dem_paper" / "lammps" / "x"
    run.mkdir(parents=True)
    (run / "provenance.json").write_text(json.dumps({"engine": "lammps", "steps": 2000, "wall_s": 10.0,
                                                     "effective_scenario": {"n_flowing": 4900, "n_base": 100}}))
    fid = fidelity.get("quick")
    c = predict_cost("en0.7-th26", fid, "lammps", results=tmp_path / "results", bench=tmp_path / "none")
    eff = fid.apply(sc_mod.get("en0.7-th26"))
    dt = contact.ContactParameters.from_restitution(eff.en, eff.kn, eff.mu, eff.mu_wall).dt
    t_typ = fid.settle_t_max + max(fid.flow_t_min, 2 * fid.steady_window) + fid.avg_t_max
    assert c["n_particles"] == eff.n_flowing + eff.n_base and c["dt"] == pytest.approx(dt)
    assert c["steps"] == round(t_typ / dt)
    assert c["particle_steps_per_s"] == pytest.approx(2000 * 5000 / 10.0)
    assert c["seconds"] == pytest.approx(c["steps"] * c["n_particles"] / 1e6)
    assert c["seconds_max"] > c["seconds"] and "committed lammps runs" in c["basis"]
    none = predict_cost("en0.7-th26", fid, "yade", results=tmp_path / "results", bench=tmp_path / "none")
    assert none["seconds"] is None and "no committed yade" in none["basis"]


def test_predict_cost_uses_runs_of_a_similar_size_and_the_measured_time_to_steady_state(tmp_path):
    """Rates from committed runs within SIZE_FACTOR of the scene's spheres when there are any; the
    flow time is the median measured t_steady of the level's committed runs of the same start kind;
    a continued run does not settle; the resume bundle (copies of runs in progress) is no measurement."""
    from harness.dem import cost

    def commit(where, n, rate, **prov):
        d = tmp_path / "results" / where
        d.mkdir(parents=True)
        (d / "provenance.json").write_text(json.dumps({
            "engine": "yade", "steps": 1000, "wall_s": 1000 * n / rate, "fidelity": {"name": "paper"},
            "effective_scenario": {"n_flowing": n, "n_base": 0}, **prov}))

    commit("dem_quick/yade/a", 1000, 2e6)
    commit("dem_paper/yade/b", 3600, 5e5, t_steady=300.0)
    commit("dem_paper/yade/c", 3600, 7e5, t_steady=150.0, start_from={"scenario": "b"})
    commit("resume_bundle/yade/b/paper", 3600, 1e9, t_steady=1.0)  # the bundle: not a measurement
    fid = fidelity.get("paper")
    eff = fid.apply(sc_mod.get("en0.7-th26"))
    n = eff.n_flowing + eff.n_base
    rest = cost.predict_cost("en0.7-th26", fid, "yade", results=tmp_path / "results", bench=tmp_path / "none")
    cont = cost.predict_cost("en0.7-th26", fid, "yade", results=tmp_path / "results", bench=tmp_path / "none",
                             continued=True)
    assert 3600 / cost.SIZE_FACTOR <= n <= 3600 * cost.SIZE_FACTOR
    assert rest["particle_steps_per_s"] == pytest.approx(6e5)  # median of the two 3600-sphere runs
    assert rest["t_simulated"] == pytest.approx(fid.settle_t_max + 300.0 + fid.avg_t_max)
    assert cont["t_simulated"] == pytest.approx(150.0 + fid.avg_t_max)
    assert cont["seconds"] < rest["seconds"]


def test_predict_cost_from_the_committed_benchmarks():
    from harness.dem.cost import benchmark_rates, predict_cost

    for eng in ("yade", "lammps"):
        assert benchmark_rates(eng), f"benchmarks/results has no {eng} rate"
        c = predict_cost("en0.5-th24-walls10x22", "paper", eng)
        assert c["seconds"] > 0 and c["steps"] > 0
    # LAMMPS is measured several times faster per particle-step than YADE (benchmarks/results/lammps.json)
    assert predict_cost("en0.7-th26", "paper", "lammps")["seconds"] < predict_cost("en0.7-th26", "paper", "yade")["seconds"]
