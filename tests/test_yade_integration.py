"""Real YADE, smoke level: collisions, a full run, kill-and-resume, corrupted checkpoints, walls, Dask,
engine failures.

The default run (``-m "not slow"``) keeps the collisions, the escape classification and the
failure handling (relative root, start-up retry, script errors): about 40 s on this busy
2-core machine. The full runs (smoke run ~2 min, kill-and-resume, corrupted checkpoints,
sidewalls, Dask, continuation; ~8 min here) are ``slow``: ``pytest -m slow tests/test_yade_integration.py``.
Everything here is skipped, with the reason, when ``yade`` is not on PATH.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from harness import scenarios as sc_mod
from harness.dem import fidelity, profiles
from harness.dem import run_scenario as _run_scenario
from harness.dem.yade import YadeEngine, calibration

pytestmark = [
    pytest.mark.yade,
    pytest.mark.skipif(not YadeEngine().available(), reason="yade not on PATH (sudo apt-get install yade)"),
]

def run_scenario(*args, engine=None, **kw):
    """`harness.dem.run_scenario` with YADE unless another engine is given."""
    return _run_scenario(*args, engine=engine or YadeEngine(), **kw)


SMOKE = fidelity.get("smoke")
#: A few (d/g)^1/2 per phase: enough to exercise every phase and checkpoint in seconds.
TINY = SMOKE.with_(settle_t_max=2.0, segment_t=1.0, flow_t_min=1.0, flow_t_max=2.0, steady_window=2.0,
                   avg_t_min=1.0, avg_t_max=1.0, log_dt=0.05)
SNAPSHOT_KEYS = {"time", "box", "periodic", "pos", "vel", "omega", "radius", "mass", "fixed", "id1", "id2", "force",
                 "contact_point", "shift", "gravity", "meta", "wall_id1", "wall_force", "wall_point"}


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    res = run_scenario("en0.5-th26", "smoke", root=str(root), progress=False)
    return root, res


# ---------------------------------------------------------------- contact law
def test_collision_restitution_and_base_contact():
    res = calibration.measure((0.5, 0.6, 0.7))
    for c in res["cases"]:
        if c["partner"] == "particle":
            # the brief's tolerance; the residual (<= 0.6 %) is the dt = t_c/50 discretisation
            assert abs(c["en_rel_error"]) < 0.01, c
        else:
            # fixed partner, same k_n and gamma_n: reduced mass m, so a larger e_n than the pair's
            assert c["en"] > c["target_en"] + 0.05, c
            assert abs(c["en_rel_error"]) < 0.02, c  # same discretisation, 1.5 x longer contact
        # t_c is counted in whole steps of t_c/50: +-2 steps
        assert abs(c["tc_rel_error"]) < 0.04, c


# ---------------------------------------------------------------- a full smoke run
@pytest.mark.slow
def test_smoke_run_flows_and_returns_a_verdict(smoke_run):
    root, res = smoke_run
    assert res.status in ("ok", "not_steady"), res.message
    d = Path(res.result_dir)
    prov = json.loads((d / "provenance.json").read_text())
    assert prov["steady_state"] is not None and prov["steady_state"]["test"].startswith("TOST")
    assert isinstance(prov["steady_state"]["steady"], bool)
    for k in ("scenario_sha256", "code_version", "engine_version", "seeds", "steps", "wall_s", "contact"):
        assert prov[k] not in (None, ""), k
    assert prov["engine_version"].startswith("20")
    status = json.loads((d / "status.json").read_text())
    assert status == res.to_dict()
    for k in ("status", "result_dir", "steps", "wall_s", "steps_per_s", "t_steady", "t_averaged", "message"):
        assert k in status
    e = np.loadtxt(d / "energy.csv", delimiter=",", skiprows=1)
    t, ke, u = e[:, 0], e[:, 1], e[:, 3]
    tilt = prov["t_tilt"]
    after = t > tilt + 5.0
    # The flow flows: mean down-slope velocity clearly positive after tilting (settled bed: ~0).
    assert np.all(u[after] > 0.1)
    assert ke[-1] > 10 * ke[t <= tilt][-1]


@pytest.mark.slow
def test_smoke_snapshots_format_and_no_escape(smoke_run):
    root, res = smoke_run
    snaps = sorted(Path(res.result_dir, "snapshots").glob("snap_*.npz"))
    assert len(snaps) >= 4 and res.n_snapshots == len(snaps)
    with np.load(snaps[-1]) as z:
        assert SNAPSHOT_KEYS <= set(z.files)
        n = len(z["radius"])
        sc = fidelity.get("smoke").apply(sc_mod.get("en0.5-th26"))
        assert n == sc.n_flowing + sc.n_base and int(z["fixed"].sum()) == sc.n_base
        pos, box = z["pos"], z["box"]
        assert np.all(pos[:, :2] >= 0) and np.all(pos[:, 0] < box[0]) and np.all(pos[:, 1] < box[1])
        # nothing escaped through the base: a flowing sphere may sink through a wide hole of the
        # glued layer (the paper's 0.39 d mean gap) onto the floor plane, centre at 0.5 d less its
        # overlap (< 0.05 d at the smoke level's k_n = 1e4 under its own weight and a few neighbours'),
        # but never below it
        assert np.all(pos[~z["fixed"], 2] > 0.45), np.sort(pos[~z["fixed"], 2])[:5]
        assert list(z["periodic"]) == [True, True, False]
        meta = json.loads(str(z["meta"]))
        assert meta["scenario"] == "en0.5-th26" and meta["contact"]["kn"] > 0
        # Contact geometry: id1's centre and id2's periodic image are one diameter apart minus overlap.
        branch = pos[z["id2"]] + z["shift"] - pos[z["id1"]]
        dist = np.linalg.norm(branch, axis=1)
        loaded = np.linalg.norm(z["force"], axis=1) > 0
        assert np.all((dist > 0.9) & (dist <= 1.01))  # YADE keeps a contact a little past touching...
        assert np.all(dist[loaded] < 1.0)  # ...but only overlapping spheres carry force
        # Repulsive contacts: the force on id1 points away from id2.
        assert np.mean(np.einsum("ij,ij->i", z["force"], branch) <= 1e-12) > 0.99


@pytest.mark.slow
def test_base_carries_the_weight(smoke_run):
    """Sign and magnitude check of the contact forces: the normal force of the fixed base on the
    flowing layer balances its weight normal to the base, N m g cos(theta), averaged over the
    snapshots (h is stationary; instantaneous base forces fluctuate by ~10 %, hence 15 %)."""
    root, res = smoke_run
    fz = []
    for p in sorted(Path(res.result_dir, "snapshots").glob("snap_*.npz")):
        with np.load(p) as z:
            fixed = z["fixed"]
            f, i1, i2 = z["force"], z["id1"], z["id2"]
            on_flow = np.where((~fixed[i1]) & fixed[i2], f[:, 2], 0) - np.where(fixed[i1] & (~fixed[i2]), f[:, 2], 0)
            wall = z["wall_force"][~fixed[z["wall_id1"]], 2].sum()
            fz.append(on_flow.sum() + wall)
            n_flow = int((~fixed).sum())
            g_n = -z["gravity"][2]
    weight = n_flow * math.pi / 6 * g_n
    assert np.mean(fz) == pytest.approx(weight, rel=0.15)


@pytest.mark.slow
def test_cli_json_of_a_finished_run(smoke_run):
    root, res = smoke_run
    proc = subprocess.run([sys.executable, "-m", "harness.cli", "run", "en0.5-th26", "--fidelity", "smoke", "--root",
                           str(root), "--json", "--quiet"], capture_output=True, text=True, timeout=120)
    out = json.loads(proc.stdout)
    assert out["status"] == res.status and out["steps"] == res.steps  # resumed = already done, not rerun


# ---------------------------------------------------------------- kill and resume
@pytest.mark.slow
def test_kill_and_resume_matches_uninterrupted(smoke_run, tmp_path):
    root, ref = smoke_run
    # kill in the middle of the flow phase (the segment after the second checkpoint is running)
    _start_and_kill(tmp_path, "'smoke'", lambda s: s["phase"] == "flow" and s["segment"] >= 2)
    res = run_scenario("en0.5-th26", "smoke", root=str(tmp_path), progress=False)
    assert res.status == ref.status
    prov = json.loads(Path(res.result_dir, "provenance.json").read_text())
    assert prov["resumes"] >= 1
    same = Path(ref.result_dir, "energy.csv").read_bytes() == Path(res.result_dir, "energy.csv").read_bytes()
    print(f"kill-and-resume: energy.csv bitwise identical to the uninterrupted run: {same}")
    # Same end state within the statistical tolerance: core nu, u, T of the averaging window within
    # 3 block standard errors (plus 1 % for nu); segments restart from identical checkpoints, so a
    # deterministic -j1 run is expected to agree far better than this.
    for k in ("nu", "u", "T"):
        a, b = ref.core[f"{k}_core"], res.core[f"{k}_core"]
        se = max(ref.core[f"{k}_core_relse"], res.core[f"{k}_core_relse"]) * abs(a)
        assert abs(a - b) <= 3 * se + 0.01 * abs(a), (k, a, b, se)


def test_an_averaging_window_continues_across_a_stop_from_its_partial_average(tmp_path):
    """A run stopped while averaging whose snapshots do not survive the stop (a resume bundle keeps
    checkpoints and partial averages only) continues its window: the resumed run ends with every
    snapshot of the window counted, no averaging restart, and its export combines the chunk with
    the later snapshots."""
    from harness.dem import chunks
    from validation import dataset

    expr = "TINY.with_(avg_t_min=3.0, avg_t_max=3.0)"
    run_dir, st = _start_and_kill(tmp_path, expr, lambda s: s["phase"] == "average" and s["snapshot_index"] >= 4)
    assert dataset.reduce_to_chunk(run_dir, upto=st["snapshot_index"], log=lambda m: None) is not None
    shutil.rmtree(run_dir / "snapshots")  # what a new session has: the bundle, no snapshots
    fid = TINY.with_(avg_t_min=3.0, avg_t_max=3.0)
    res = run_scenario("en0.5-th26", fid, root=str(tmp_path), progress=False)
    assert res.failure is None, res.message
    prov = json.loads(Path(res.result_dir, "provenance.json").read_text())
    assert prov["avg_restarts"] == [] and prov["resumes"] >= 1
    assert prov["averaging_parts"] == {"chunks": [[0, st["snapshot_index"]]], "snapshots": 6 - st["snapshot_index"]}
    # 3 (d/g)^1/2 of averaging at one snapshot per 0.5: six snapshots, the chunk's and the resumed run's
    assert res.n_snapshots == 6 and res.core["n_snapshots"] == 6
    assert [(c.i0, c.i1) for c in chunks.list_chunks(run_dir)] == [(0, st["snapshot_index"])]
    prof = dataset.coarse_grain_run(run_dir, False, 60.0)
    assert prof["w1"].attrs["n_snapshots"] == 6 and "combined from 2" in prof["w1"].attrs["stderr"]


# ---------------------------------------------------------------- corrupted checkpoints
TINY_CODE = ("from harness.dem import fidelity; TINY = fidelity.get('smoke').with_(settle_t_max=2.0, segment_t=1.0, "
             "flow_t_min=1.0, flow_t_max=2.0, steady_window=2.0, avg_t_min=1.0, avg_t_max=1.0, log_dt=0.05)")


def _start_and_kill(root, fid_expr, until, timeout=300):
    """Run en0.5-th26 in a child process and SIGKILL it (and its YADE) once ``until(state)`` holds."""
    code = (f"{TINY_CODE}; from harness.dem import run_scenario; from harness.dem.yade import YadeEngine; "
            f"run_scenario('en0.5-th26', {fid_expr}, root={str(root)!r}, progress=False, engine=YadeEngine())")
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    state = Path(root) / "yade" / "en0.5-th26" / "smoke" / "state.json"
    t0 = time.time()
    st = None
    try:
        while time.time() - t0 < timeout and proc.poll() is None:
            try:
                st = json.loads(state.read_text())
                if until(st):
                    break
            except (OSError, json.JSONDecodeError, KeyError):
                pass
            time.sleep(0.2)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    if st is None or st["phase"] == "done":
        pytest.skip("the run finished before it could be interrupted")
    return state.parent, json.loads(state.read_text())


@pytest.mark.slow
def test_corrupted_checkpoint_falls_back(tmp_path):
    d, st = _start_and_kill(tmp_path, "TINY", lambda s: len(s["history"]) >= 1 and s["checkpoint"])
    bad = d / st["checkpoint"]
    bad.write_bytes(b"garbage" + bad.read_bytes()[100:200])
    res = run_scenario("en0.5-th26", TINY, root=str(tmp_path), progress=False)
    assert res.status in ("ok", "not_steady"), res.message
    assert "sha256" in res.message
    prov = json.loads((d / "provenance.json").read_text())
    assert st["checkpoint"] in prov["recovered_from_corrupt"]


@pytest.mark.slow
def test_all_checkpoints_corrupted_restarts_cleanly(tmp_path):
    d, st = _start_and_kill(tmp_path, "TINY", lambda s: bool(s["checkpoint"]))
    for p in (d / "checkpoints").iterdir():
        p.write_bytes(b"not a checkpoint")
    res = run_scenario("en0.5-th26", TINY, root=str(tmp_path), progress=False)
    assert res.status in ("ok", "not_steady"), res.message
    assert "restarted cleanly" in res.message
    e = np.loadtxt(d / "energy.csv", delimiter=",", skiprows=1)
    assert np.all(np.diff(e[:, 0]) > 0) and e[0, 0] < 0.2  # one clean history from t = 0


# ---------------------------------------------------------------- sidewalls and failures
@pytest.mark.slow
def test_sidewalls_hold_the_flow(tmp_path):
    sc = sc_mod.Scenario(id="test-walls", en=0.6, theta=26.0, lx=5.0, ly=6.0, n_flowing=420, n_base=27,
                         sidewalls=True)
    res = run_scenario(sc, TINY.with_(flow_t_max=3.0, steady_window=3.0, flow_t_min=3.0), root=str(tmp_path),
                       progress=False)
    assert res.status in ("ok", "not_steady"), res.message
    snap = sorted(Path(res.result_dir, "snapshots").glob("snap_*.npz"))[-1]
    with np.load(snap) as z:
        y = z["pos"][:, 1]
        assert np.all((y > 0) & (y < 6.0)) and list(z["periodic"]) == [True, False, False]
        # Wall contacts push inward: +y near y = 0, -y near y = l_y.
        wy, wz, fy = z["wall_point"][:, 1], z["wall_point"][:, 2], z["wall_force"][:, 1]
        # side-wall contacts: contact point on a wall face (floor contacts have z = 0)
        side = (np.minimum(wy, 6.0 - wy) < 0.01) & (wz > 0.01) & (np.abs(fy) > 1e-9)
        assert side.sum() > 0
        assert np.all(np.sign(fy[side]) == np.where(wy[side] < 3.0, 1, -1))


def test_escape_is_a_classified_failure(tmp_path):
    """Particles leaving the domain end the scenario as a classified 'escape' failure with its log
    kept (not an exception): absurdly soft contacts (k_n = 10 m g/d, static overlap ~1 d under the
    pile's weight) on a base-less floor let spheres sink through it."""
    sc = sc_mod.Scenario(id="test-soft", en=0.5, theta=26.0, lx=5.0, ly=5.0, n_flowing=300, n_base=0, kn=10.0)
    res = run_scenario(sc, TINY.with_(kn=None), root=str(tmp_path), progress=False)
    assert res.status == "failed" and res.failure == "escape", res.message
    assert "left the domain" in res.message
    assert Path(res.result_dir, "run.log").stat().st_size > 0
    assert json.loads(Path(res.result_dir, "status.json").read_text())["status"] == "failed"


@pytest.mark.slow
def test_profiles_from_snapshots(smoke_run):
    root, res = smoke_run
    a = profiles.averaged(sorted(Path(res.result_dir, "snapshots").glob("snap_*.npz")))
    # Dense core of a chute flow (paper Fig. 4: 0.5 < nu < 0.64 in the core)
    assert 0.45 < a["nu_core"] < 0.66
    assert a["u_core"] > a["u_b"] > 0


# ---------------------------------------------------------------- Dask executor
@pytest.mark.slow
def test_dask_executor_runs_the_same_tasks(tmp_path):
    distributed = pytest.importorskip("distributed", reason="Dask not installed: pip install 'ekt-harness[dask]'")
    from harness.dem.executor import RunTask, map_scenarios

    tasks = [RunTask("en0.5-th26", TINY, root=str(tmp_path)), RunTask("no-such-scenario", "smoke", root=str(tmp_path))]
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cl:
        res = map_scenarios(tasks, scheduler=cl.scheduler_address)
    assert res[0].status in ("ok", "not_steady") and res[0].scenario == "en0.5-th26"
    assert res[1].status == "invalid_input"


# ---------------------------------------------------------------- continuation
@pytest.mark.slow
def test_new_angle_and_stiffer_level_start_from_an_end_state(tmp_path):
    """A neighbouring angle starts from a finished run's end state (as the paper raised theta), and
    a stiffer level with the same particles continues from it (contacts rebuilt, k_n changed)."""
    a = run_scenario("en0.5-th26", TINY, root=str(tmp_path), progress=False)
    assert a.status in ("ok", "not_steady"), a.message
    b = run_scenario("en0.5-th28", TINY, root=str(tmp_path), progress=False, start_from=("en0.5-th26", "smoke"))
    assert b.status in ("ok", "not_steady"), b.message
    pb = json.loads(Path(b.result_dir, "provenance.json").read_text())
    pa = json.loads(Path(a.result_dir, "provenance.json").read_text())
    assert pb["start_from"]["scenario"] == "en0.5-th26"
    assert pb["t_tilt"] == pytest.approx(pa["t_end"])  # no new settling: it starts where a ended
    assert pb["segments"][0]["phase"] == "flow"
    stiff = TINY.with_(name="tiny-stiff", kn=2.0e4)
    c = run_scenario("en0.5-th26", stiff, root=str(tmp_path), progress=False, start_from=("en0.5-th26", "smoke"))
    assert c.status in ("ok", "not_steady"), c.message
    with np.load(sorted(Path(c.result_dir, "snapshots").glob("snap_*.npz"))[-1]) as z:
        assert json.loads(str(z["meta"]))["contact"]["kn"] == pytest.approx(2.0e4 * math.pi / 6)
    bad = run_scenario("en0.5-th26-walls10x22", TINY, root=str(tmp_path), progress=False,
                       start_from=("en0.5-th26", "smoke"))
    assert bad.status == "invalid_input" and "incompatible" in bad.message


# ---------------------------------------------------------------- engine failures say why
def _yade_wrapper(tmp_path, body: str) -> str:
    """A ``yade`` stand-in: ``body`` runs for segment calls; ``--version`` goes to the real yade."""
    real = YadeEngine().require()
    p = tmp_path / "yade-wrapper"
    p.write_text(f"#!/bin/sh\ncase \" $* \" in *\" --version \"*) exec {real} \"$@\";; esac\n"
                 f"echo call >> {tmp_path}/calls\n{body}\n")
    p.chmod(0o755)
    return str(p)


def test_default_relative_root_and_a_start_up_retry(tmp_path, monkeypatch):
    """As a user types it (root ``runs``, relative to the working directory); the first segment
    call dies before a step with no error of the script (as a broken start-up does): it is run
    again from the same state, recorded in the provenance, and the run completes."""
    monkeypatch.chdir(tmp_path)
    real = YadeEngine().require()
    exe = _yade_wrapper(tmp_path, f"if [ $(wc -l < {tmp_path}/calls) -eq 1 ]; then echo 'Killed'; exit 137; fi\n"
                                  f"exec {real} \"$@\"")
    res = run_scenario("en0.5-th26", TINY, root="runs", engine=YadeEngine(executable=exe), progress=False)
    assert res.status in ("ok", "not_steady"), res.message
    d = tmp_path / "runs" / "yade" / "en0.5-th26" / TINY.name
    assert (d / "energy.csv").exists() and res.steps > 0
    prov = json.loads((d / "provenance.json").read_text())
    assert [r["segment"] for r in prov["segment_retries"]] == ["seg_0001"]
    # the generated script wrote every flowing segment's end-state heights (layering check)
    flowing = [g for g in prov["segments"] if g["phase"] != "settle"]
    assert len(prov["layering"]) == len(flowing) > 0
    assert all(g["threads"] == 1 for g in prov["segments"])  # YadeEngine() runs -j1; recorded per segment
    assert all(0.0 <= rec["psi"] <= 1.0 and not rec["ordered"] for rec in prov["layering"])


def test_a_script_error_is_not_retried_and_shown(tmp_path):
    exe = _yade_wrapper(tmp_path, "echo 'Traceback (most recent call last):'; echo '  File \"script.py\"'; "
                                  "echo \"KeyError: 'snapshot_dir'\"; exit 1")
    res = run_scenario("en0.5-th26", TINY, root=str(tmp_path / "runs"), engine=YadeEngine(executable=exe),
                       progress=False)
    assert res.status == "failed" and res.failure == "crash", res.message
    assert "KeyError: 'snapshot_dir'" in res.message
    assert len((tmp_path / "calls").read_text().splitlines()) == 1


@pytest.mark.slow
def test_a_committed_entry_continues_the_same_trajectory_as_its_run(tmp_path):
    """As the LAMMPS test of the same name: a run started from an exported entry's checkpoint
    is the run started from the original run directory (single-threaded YADE is deterministic
    for the same checkpoint file), row for row of the energy series."""
    from validation import dataset

    src = run_scenario("en0.5-th26", TINY, root=tmp_path / "a", progress=False)
    assert src.failure is None, src.message
    entry = dataset.export_run(src.result_dir, tmp_path / "results", log=lambda m: None)
    a = run_scenario("en0.7-th26", TINY, root=tmp_path / "a", progress=False, start_from=("en0.5-th26", TINY.name))
    b = run_scenario("en0.7-th26", TINY, root=tmp_path / "b", progress=False, start_from=str(entry))
    assert a.failure is None and b.failure is None, (a.message, b.message)
    e1 = (tmp_path / "a" / "yade" / "en0.7-th26" / TINY.name / "energy.csv").read_text()
    e2 = (tmp_path / "b" / "yade" / "en0.7-th26" / TINY.name / "energy.csv").read_text()
    assert e1 == e2 and len(e1.splitlines()) > 10


# ---------------------------------------------------------------- fixed boxes in the periodic cell
_FLOOR_DRIVER = r'''
import json, sys
src = open(sys.argv[1]).read().rsplit("FLOWING = list(", 1)[0]  # the script's definitions, not its run
exec(src)
FLOWING = list(range(N_BASE, N_BASE + N_FLOWING))
legacy = sys.argv[3] == "legacy"
build()
size = (LX, LY_CELL, LZ)
boxes = [b for b in O.bodies if b is not None and b.shape.__class__.__name__ == "Box"]
longest = max(2 * b.shape.extents[k] / size[k] for b in boxes for k in range(3))
floor = [b for b in boxes if abs(b.state.pos[2] + b.shape.extents[2] - Z0) < 1e-9 and b.shape.extents[1] < 0.5 * LY_CELL]
area = sum(4 * b.shape.extents[0] * b.shape.extents[1] for b in floor)
# One sphere left over the exposed floor, at an unwrapped x three periods downstream, at rest
keep = FLOWING[0]
for b in list(O.bodies):
    if b is not None and b.shape.__class__.__name__ == "Sphere" and b.id != keep:
        O.bodies.erase(b.id)
s = O.bodies[keep]
s.state.pos = Vector3(3.3 * LX, 0.4 * LY_CELL, Z0 + 0.52)
s.state.vel = Vector3(0, 0, 0)
if legacy:  # the floor as it was: one box three periods long (allowBiggerThanPeriod)
    for b in floor:
        O.bodies.erase(b.id)
    O.bodies.append(utils.box((0.5 * LX, 0.5 * LY_CELL, Z0 - 0.5), (1.5 * LX, 1.5 * LY_CELL, 0.5),
                              material=O.materials[0], fixed=True, mask=MASK_FIXED))
    O.engines = engines(0.0)
    O.engines[1].allowBiggerThanPeriod = True
O.save(sys.argv[2])
O.load(sys.argv[2])
retile_long_boxes()
O.engines = engines(0.0)
O.dt = DT
O.run(int(1.0 / DT), True)
print("RESULT " + json.dumps({"longest": longest, "floor_area": area, "cell_area": LX * LY_CELL,
                              "z": O.bodies[keep].state.pos[2] - Z0}), flush=True)
'''


@pytest.mark.parametrize("walls", [False, True])
def test_the_floor_holds_a_sphere_far_downstream_after_a_load(tmp_path, walls):
    """No fixed box is longer than a quarter of the cell, the floor tiles cover the cell, and a sphere
    resting on the bare floor at an unwrapped x three periods downstream stays on it over 1 (d/g)^½
    after an O.load. The floor as it was (one box three periods long) lost such spheres: one fell
    through it in a paper-level run (en0.7-th26, t = 947); a checkpoint holding such a box is
    re-tiled on load (`retile_long_boxes`), which this also exercises for the legacy floor."""
    from harness.dem.contact import ContactParameters
    from yade_scripts.generate import generate

    sc = SMOKE.apply(sc_mod.get("en0.5-th26-walls10x22" if walls else "en0.5-th26"))
    c = ContactParameters.from_restitution(sc.en, sc.kn, sc.mu, sc.mu_wall)
    script = tmp_path / "s.py"
    script.write_text(generate(sc, "smoke", c))
    driver = tmp_path / "driver.py"
    driver.write_text(_FLOOR_DRIVER)
    out = {}
    for mode in ("tiled", "legacy"):
        p = subprocess.run(["yade", "-n", "-j1", "-x", str(driver), str(script), str(tmp_path / f"{mode}.bin.gz"), mode],
                           capture_output=True, text=True, timeout=300)
        line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
        assert line, p.stdout[-2000:] + p.stderr[-2000:]
        out[mode] = json.loads(line[0][7:])
    assert out["tiled"]["longest"] <= 0.25 + 1e-9
    assert out["tiled"]["floor_area"] == pytest.approx(out["tiled"]["cell_area"], rel=1e-12)
    # resting on the floor: centre 0.5 d above it, less the static overlap m g / k_n (< 1e-3 d here)
    for mode in ("tiled", "legacy"):
        assert out[mode]["z"] == pytest.approx(0.5, abs=0.01), (mode, out)


def test_a_yade_run_starts_from_a_packing_built_from_a_continuum_profile(tmp_path):
    """The continuum start (`harness.dem.continuum_start`) on the second engine: YADE imports the
    glued layer and the packing, tilted from t = 0; its first logged kinetic energy is the
    packing's within 15 % (one log interval of a flowing, not collapsing, state), nothing
    escapes, and the provenance names the start."""
    from harness.dem.continuum_start import write_start_state
    from harness.dem.run import StateStart

    eff = TINY.apply(sc_mod.get("en0.5-th26"))
    z = np.linspace(1.5, 1.5 + 2.2 * eff.holdup, 60)
    prof = {"z": z, "nu": np.full_like(z, 0.45), "u": 0.5 * (z - 1.5), "T": np.full_like(z, 0.05)}
    path = tmp_path / "start.npz"
    write_start_state(eff, prof, path)
    a = np.load(path)
    flow = ~a["fixed"]
    ke0 = 0.5 * (math.pi / 6) * float((a["vel"][flow] ** 2).sum())
    r = run_scenario("en0.5-th26", TINY, root=tmp_path, progress=False,
                     start_from=StateStart(str(path), {"continuum": "synthetic"}))
    assert r.failure is None and r.status in ("ok", "not_steady", "ordered"), r.message
    d = tmp_path / "yade" / "en0.5-th26" / TINY.name
    e = np.loadtxt(d / "energy.csv", delimiter=",", skiprows=1)
    assert json.loads((d / "provenance.json").read_text())["start_from"] == {"continuum": "synthetic", "t": 0.0}
    assert e[0, 0] == pytest.approx(TINY.log_dt, abs=1e-3)  # the first log interval: tilted flow from t = 0
    assert e[0, 1] == pytest.approx(ke0, rel=0.15)
