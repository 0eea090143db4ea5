"""Partial averages of an averaging window (`harness.dem.chunks`): an average kept across work
sessions as chunks equals the average of the snapshots it replaced, its error stays an honest
error of the mean, and the lifecycle continues a window from chunks instead of restarting it.

Synthetic particle data (a sheared column of spheres without contacts): the claims here are about
the bookkeeping and the statistics, not about an engine."""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from harness.dem import chunks, profiles
from harness.snapshot import write_snapshot
from tests.test_steady import ar1, var_mean_ar1

BOX = (6.0, 6.0, 20.0)
N_BASE, N_FLOW = 36, 300


def _column(t: float, rng, amp: float) -> dict:
    """Glued base (6 x 6 at z = 0.5) and 300 flowing spheres in z 1..12 (nu ~ 0.4) with u = z plus
    noise; ``amp`` (one AR(1) value per snapshot) moves the whole column's mean velocity."""
    g = (np.arange(6) + 0.5)
    base = np.array([[x, y, 0.5] for x in g for y in g])
    flow = np.column_stack([rng.uniform(0, 6, N_FLOW), rng.uniform(0, 6, N_FLOW), rng.uniform(1.0, 12.0, N_FLOW)])
    pos = np.vstack([base, flow])
    vel = np.zeros_like(pos)
    vel[N_BASE:, 0] = flow[:, 2] + amp + rng.normal(0, 0.3, N_FLOW)
    vel[N_BASE:, 1:] = rng.normal(0, 0.3, (N_FLOW, 2))
    n = len(pos)
    return dict(time=t, box=np.array(BOX), periodic=np.array([True, True, False]), pos=pos, vel=vel,
                omega=np.zeros((n, 3)), radius=np.full(n, 0.5), mass=np.full(n, math.pi / 6),
                fixed=np.arange(n) < N_BASE)


def _run_dir(tmp_path, n: int, seed: int = 0, phi: float = 0.6):
    run = tmp_path / "run"
    (run / "snapshots").mkdir(parents=True)
    rng = np.random.default_rng(seed)
    amps = ar1(n, phi, 0.5, rng)
    for i in range(n):
        write_snapshot(run / "snapshots" / f"snap_{i:06d}.npz", **_column(100.0 + 2.0 * i, rng, amps[i]))
    (run / "scene.json").write_text(json.dumps({"sidewalls": False, "lz": 20.0, "n_base": N_BASE}))
    (run / "state.json").write_text(json.dumps({"phase": "average", "avg_i0": 0, "snapshot_index": n}))
    return run


def test_combined_slab_errors_are_errors_of_the_mean_of_an_ar1_series():
    """Two halves of a stationary AR(1) series (known variance of the mean), combined as
    independent partial means: the combined mean is the whole series' mean, and its standard
    error matches the exact one (the halves' correlation across their boundary is one of ~4000
    lags). The spread over 60 seeds of SE/exact: the blocking estimator's own ~10 % scatter."""
    from harness.time_mean import mean_standard_error

    n, phi = 4096, 0.8
    exact = math.sqrt(var_mean_ar1(n, phi, 1.0))
    ratios = []
    for seed in range(60):
        x = ar1(n, phi, 1.0, np.random.default_rng(seed))[:, None] + np.zeros((1, 3))
        parts = []
        for h in (x[: n // 2], x[n // 2:]):
            st = {"z": [0.5, 1.5, 2.5], "n": len(h), "h_com": 0.0}
            for k in ("nu", "u", "T"):
                st[k] = h.mean(0).tolist()
                st[f"{k}_se"] = np.asarray(mean_standard_error(h), float).tolist()
            parts.append(st)
        c = profiles.combine(parts)
        assert c["n"] == n
        assert np.allclose(c["u"], x.mean(0), rtol=0, atol=1e-12)
        ratios.append(c["u_se"][0] / exact)
    # blocking is biased low by a few % at n/2 = 2048 samples of tau ~ 9; +-15 % on the mean ratio
    assert 0.85 < np.mean(ratios) < 1.15


def test_an_average_kept_as_chunks_equals_the_average_of_its_snapshots(tmp_path):
    """The export's profiles of a window whose first 24 of 40 snapshots survive only as a chunk
    equal those of all 40 snapshots: means to the 8 digits a chunk's CSV keeps, standard errors
    to the blocking estimator's scatter (independent partial means vs one blocked series)."""
    from validation import dataset

    run = _run_dir(tmp_path, 40)
    whole = dataset.coarse_grain_run(run, False, 20.0)
    c = dataset.reduce_to_chunk(run, upto=24, log=lambda m: None)
    assert (c.i0, c.i1) == (0, 24) and (c.path / chunks.SLAB).exists()
    for i in range(24):  # a new session: the bundle kept the chunk, not the snapshots
        (run / "snapshots" / f"snap_{i:06d}.npz").unlink()
    parts = dataset.coarse_grain_run(run, False, 20.0)
    for k in dataset.WIDTHS:
        a, b = whole[k], parts[k]
        assert np.array_equal(a["z"].to_numpy(), b["z"].to_numpy()) or np.allclose(a["z"], b["z"], rtol=1e-8)
        flow = a["nu"].to_numpy() > 0.05  # where there is material (ratio fields defined)
        for f in ("nu", "vx", "T"):
            np.testing.assert_allclose(b[f].to_numpy()[flow], a[f].to_numpy()[flow], rtol=1e-6, atol=1e-9)
        r = b["vx_se"].to_numpy()[flow] / a["vx_se"].to_numpy()[flow]
        assert 0.5 < np.median(r) < 2.0, (k, np.median(r))
        assert b.attrs["n_snapshots"] == 40 and "combined from 2" in b.attrs["stderr"]
    # the stopping rule sees the same window: core values as from all 40 snapshots
    from harness.dem.run.phases import Run as _Run

    ref = _run_dir(tmp_path / "ref", 40)  # the same seed: the same 40 snapshots
    r = SimpleNamespace(dir=run)
    r.window = lambda s: _Run.window(r, s)
    got = _Run.core_stats(r, json.loads((run / "state.json").read_text()))
    want = profiles.averaged([ref / "snapshots" / f"snap_{i:06d}.npz" for i in range(40)])
    assert got["n_snapshots"] == 40
    assert got["u_core"] == pytest.approx(want["u_core"], rel=1e-12)
    assert 0.5 < got["u_core_relse"] / want["u_core_relse"] < 2.0


def test_a_chunk_needs_every_snapshot_of_its_range(tmp_path):
    from validation import dataset

    run = _run_dir(tmp_path, 10)
    (run / "snapshots" / "snap_000003.npz").unlink()
    with pytest.raises(ValueError, match=r"snapshots \[3\]"):
        dataset.reduce_to_chunk(run, log=lambda m: None)
    assert dataset.reduce_to_chunk(_run_dir(tmp_path / "b", 3), log=lambda m: None) is None  # < 4 snapshots


def _fake_run(run):
    return SimpleNamespace(dir=run, snapdir=run / "snapshots", notes=[])


def test_a_resumed_window_continues_from_its_chunks_and_restarts_only_when_they_do_not_cover_it(tmp_path):
    from harness.dem.run.phases import Run as _Run
    from validation import dataset

    run = _run_dir(tmp_path, 12)
    dataset.reduce_to_chunk(run, upto=8, log=lambda m: None)
    for i in range(8):
        (run / "snapshots" / f"snap_{i:06d}.npz").unlink()
    st = {"phase": "average", "avg_i0": 0, "snapshot_index": 12, "t": 124.0, "t_avg0": 100.0}
    r = _fake_run(run)
    _Run.restart_average_if_snapshots_lost(r, st)
    assert st["t_avg0"] == 100.0 and r.notes == [] and "avg_restarts" not in st
    # a rolled-back state (fall-back checkpoint) before the chunk's end makes the chunk stale
    _Run.rollback(SimpleNamespace(dir=run, segdir=run / "segments", snapdir=run / "snapshots",
                                  ckdir=run / "checkpoints", write_energy=lambda s: None),
                  {"snapshot_index": 6, "segments": []})
    assert chunks.list_chunks(run) == []
    st2 = dict(st, snapshot_index=6)
    _Run.restart_average_if_snapshots_lost(r, st2)
    # snapshots 0..5 were only in the dropped chunk: the window restarts at the resume
    assert st2["t_avg0"] == 124.0 and st2["avg_i0"] == 6 and st2["avg_restarts"][0]["snapshots_lost"] == 6
    assert chunks.snapshot_files(run) == {}
    # after a restart, a later resume with the new window's snapshots all kept does not restart again
    (run / "snapshots").mkdir(exist_ok=True)
    for i in range(6, 9):
        (run / "snapshots" / f"snap_{i:06d}.npz").write_bytes(b"x")
    st2.update(snapshot_index=9, t=130.0)
    _Run.restart_average_if_snapshots_lost(r, st2)
    assert st2["t_avg0"] == 124.0 and len(st2["avg_restarts"]) == 1


def test_the_window_of_a_state_written_before_avg_i0_was_recorded(tmp_path):
    """Older states name no window start: 0 without an averaging restart, else the first
    snapshot the restart left (or nothing covers the window: it restarts again)."""
    run = _run_dir(tmp_path, 6)
    assert chunks.window_start({"snapshot_index": 6}, run) == 0
    for i in range(2):
        (run / "snapshots" / f"snap_{i:06d}.npz").unlink()
    old = {"snapshot_index": 6, "avg_restarts": [{"t": 1.0}]}
    assert chunks.window_start(old, run) == 2
    assert chunks.window_start(dict(old, avg_i0=1), run) == 1
    shutil.rmtree(run / "snapshots")
    assert chunks.window_start(old, run) == 0


def test_the_report_lists_bundled_runs_with_what_their_window_kept(tmp_path):
    """A run in the resume bundle shows as in progress with its averaged time and how much of
    its averaging window is kept as partial averages (what survives the next resume)."""
    from validation import dataset

    run = _run_dir(tmp_path / "src", 8)
    dataset.reduce_to_chunk(run, upto=6, log=lambda m: None)
    dest = tmp_path / "results" / dataset.RESUME_DIR / "yade" / "en0.7-th26" / "paper"
    dest.mkdir(parents=True)
    shutil.copytree(run / chunks.CHUNK_DIR, dest / chunks.CHUNK_DIR)
    st = {"phase": "average", "t": 130.0, "t_tilt": 20.0, "t_avg0": 114.0, "avg_i0": 0, "snapshot_index": 8,
          "steps": 10, "wall_s": 2.0, "core": {"max_core_relse": 0.03}}
    (dest / "state.json").write_text(json.dumps(st))
    (row,) = dataset.in_progress(tmp_path / "results")
    assert (row["engine"], row["scenario"], row["level"], row["phase"]) == ("yade", "en0.7-th26", "paper", "average")
    assert row["t_averaged"] == 16.0 and row["t_flow"] == 110.0
    assert row["window_snapshots"] == 8 and row["kept_as_chunks"] == 6 and row["max_core_relse"] == 0.03
    from harness.dem import fidelity

    assert (row["avg_t_max"], row["avg_tol"]) == (fidelity.get("paper").avg_t_max, fidelity.get("paper").avg_tol)


def test_the_resume_bundle_keeps_an_averaging_run_as_state_checkpoint_and_chunk(tmp_path):
    """scripts/dem_resume_bundle on a run averaging: the bundle holds its state, the checkpoint
    the state names and a partial average of the snapshots that state wrote (never the snapshots);
    restored into an empty root, the averaging window is covered."""
    import subprocess

    root = tmp_path / "runs"
    run = _run_dir(root / "yade" / "en0.7-th26", 8)
    run = run.rename(root / "yade" / "en0.7-th26" / "paper")
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "ckpt_0003.bin.gz").write_bytes(b"ck")
    (run / "checkpoints" / "ckpt_0002.bin.gz").write_bytes(b"older")
    st = json.loads((run / "state.json").read_text())
    st.update(checkpoint="checkpoints/ckpt_0003.bin.gz", snapshot_index=6,  # 6 of 8 saved
              history=[{"segment": 2, "checkpoint": "checkpoints/ckpt_0002.bin.gz"}])
    (run / "state.json").write_text(json.dumps(st))
    repo = Path(__file__).resolve().parents[1]
    dest = tmp_path / "bundle"
    out = subprocess.run([str(repo / "scripts" / "dem_resume_bundle"), str(root)], cwd=repo, capture_output=True,
                         text=True, env={**os.environ, "DEST": str(dest)}, timeout=300)
    assert out.returncode == 0, out.stderr
    kept = dest / "yade" / "en0.7-th26" / "paper"
    assert (kept / "checkpoints" / "ckpt_0003.bin.gz").exists() and not (kept / "snapshots").exists()
    # one checkpoint per running run: the latest, not its fall-backs (the bundle's size in git)
    assert sorted(p.name for p in (kept / "checkpoints").iterdir()) == ["ckpt_0003.bin.gz"]
    assert [(c.i0, c.i1) for c in chunks.list_chunks(kept)] == [(0, 6)]
    new = tmp_path / "new"
    out = subprocess.run([str(repo / "scripts" / "dem_resume_bundle"), "--restore", str(new)], cwd=repo,
                         capture_output=True, text=True, env={**os.environ, "DEST": str(dest)},
                         timeout=60)
    assert out.returncode == 0, out.stderr
    back = new / "yade" / "en0.7-th26" / "paper"
    assert chunks.covered(back, 0, json.loads((back / "state.json").read_text())["snapshot_index"]) == 6


def test_an_export_of_chunks_from_an_earlier_cg_says_so(tmp_path):
    """Profiles combined from a chunk another CG version wrote carry a ``mixed:`` code (the
    report then labels the entry "coarse-grained by an earlier CG version"); chunks of today's
    CG with or without later snapshots carry today's code."""
    from validation import dataset

    run = _run_dir(tmp_path, 12)
    c = dataset.reduce_to_chunk(run, upto=8, log=lambda m: None)
    now = dataset.cg_code()
    assert dataset.combined_cg_code([c], True) == now
    assert dataset.combined_cg_code([c], False) == now
    assert json.loads((c.path / chunks.META).read_text())["cg_code"] == now
    old = SimpleNamespace(meta=lambda: {"cg_code": "0123456789abcdef"})
    # the export records it: a chunk rewritten as if an older CG had made it
    meta = json.loads((c.path / chunks.META).read_text())
    (c.path / chunks.META).write_text(json.dumps(dict(meta, cg_code="0123456789abcdef")))
    (run / "provenance.json").write_text(json.dumps({"scenario": "en0.7-th26", "engine": "yade",
                                                     "fidelity": {"name": "paper"},
                                                     "effective_scenario": {"sidewalls": False, "lz": 20.0}}))
    (run / "status.json").write_text(json.dumps({"status": "ok"}))
    for i in range(8):  # a new session: the chunk stands for its snapshots
        (run / "snapshots" / f"snap_{i:06d}.npz").unlink()
    dataset.export_run(run, tmp_path / "results", log=lambda m: None)
    e = dataset.load_entry(tmp_path / "results", "paper", "yade", "en0.7-th26")
    assert e.cg_code == "mixed:" + ",".join(sorted(["0123456789abcdef", now]))  # the report: "earlier CG version"
    # the entry keeps the window's slab series (chunk + snapshots after it): its core errors can be redone
    assert e.series is not None and len(e.series["t"]) == e.profiles["w1"].attrs["n_snapshots"]
    assert dataset.series_errors(e)["u_core_tau"] > 0
    (c.path / chunks.META).write_text(json.dumps(meta))
    assert dataset.combined_cg_code([old], False) == "0123456789abcdef"
    assert dataset.combined_cg_code([old, c], True) == "mixed:" + ",".join(sorted(["0123456789abcdef", now]))


def _bundle(results, run, state_extra=None, engine="yade"):
    """Put a run's chunks and averaging state into the resume bundle under ``results``."""
    from validation import dataset

    dest = results / dataset.RESUME_DIR / engine / "en0.7-th26" / "paper"
    dest.mkdir(parents=True)
    shutil.copytree(run / chunks.CHUNK_DIR, dest / chunks.CHUNK_DIR)
    shutil.copyfile(run / "scene.json", dest / "scene.json")
    st = {"phase": "average", "t": 150.0, "t_tilt": 20.0, "t_avg0": 100.0, "avg_i0": 0, "snapshot_index": 24,
          **(state_extra or {})}
    (dest / "state.json").write_text(json.dumps(st))
    return dest


def _committed(results, run, engine="lammps"):
    """A committed entry (manifest last) holding the whole-window CG profiles of ``run``."""
    from validation import dataset
    from validation.cache import write_manifest

    d = dataset.entry_dir(results, "paper", engine, "en0.7-th26")
    d.mkdir(parents=True)
    names = dataset.write_profiles(d, dataset.coarse_grain_run(run, False, 20.0))
    prov = {"scenario": "en0.7-th26", "engine": engine, "steps": 1}
    (d / "provenance.json").write_text(json.dumps(prov))
    (d / "status.json").write_text(json.dumps({"status": "ok"}))
    write_manifest(d, dataset.entry_key(prov), {"cg_code": dataset.cg_code()},
                   names + ["provenance.json", "status.json"])


def test_a_run_still_averaging_is_compared_provisionally_with_the_other_engines_entry(tmp_path):
    """The bundle's partial averages (24 snapshots) against a committed entry of the other engine:
    the same flow statistics (another seed) agree in every core quantity; the same flow moving
    2 (g d)^½ faster (8 combined s.e. of core u: the column's AR(1) velocity makes them ~0.25)
    does not agree in u_core."""
    from validation import dataset, stage_compare

    ref = _run_dir(tmp_path / "ref", 40, seed=1)
    results = tmp_path / "results"
    _committed(results, ref)
    same = _run_dir(tmp_path / "same", 24, seed=2)
    dataset.reduce_to_chunk(same, log=lambda m: None)
    _bundle(results, same)
    got = stage_compare.provisional_engine_agreement(results)
    by = {r["quantity"]: r for r in got["rows"]}
    assert set(got["profiles"][("paper", "en0.7-th26", "yade")]) == {"lammps", "yade"}
    assert {"nu_core", "u_core", "T_core"} <= set(by)
    r = by["u_core"]
    assert (r["engine_in_progress"], r["n_snapshots"], r["steady"], r["cg_current"]) == ("yade", 24, True, True)
    assert (r["t_first"], r["t_last"]) == (100.0, 146.0)  # snapshots every 2 from t = 100
    assert all(by[q]["agree"] for q in ("nu_core", "u_core", "T_core")), {q: by[q]["z"] for q in by}

    fast = _run_dir(tmp_path / "fast", 24, seed=2)
    for f in sorted((fast / "snapshots").glob("*.npz")):  # the same flow, 2 faster
        with np.load(f) as z:
            d = {k: z[k] for k in z.files}
        d["vel"][~d["fixed"].astype(bool), 0] += 2.0
        write_snapshot(f, **{k: d[k] for k in ("time", "box", "periodic", "pos", "vel", "omega", "radius",
                                                "mass", "fixed")})
    dataset.reduce_to_chunk(fast, log=lambda m: None)
    shutil.rmtree(results / dataset.RESUME_DIR)
    _bundle(results, fast)
    by = {r["quantity"]: r for r in stage_compare.provisional_engine_agreement(results)["rows"]}
    assert not by["u_core"]["agree"] and by["u_core"]["z"] < -3 and by["nu_core"]["agree"]

    # a chunk ending before the state's snapshot index (the last few snapshots were not reduced):
    # the comparison uses what the chunks hold and coarse-grains nothing
    part = _run_dir(tmp_path / "part", 24, seed=2)
    dataset.reduce_to_chunk(part, upto=20, log=lambda m: None)
    shutil.rmtree(results / dataset.RESUME_DIR)
    _bundle(results, part)
    by = {r["quantity"]: r for r in stage_compare.provisional_engine_agreement(results)["rows"]}
    assert by["u_core"]["n_snapshots"] == 20 and by["u_core"]["t_last"] == 138.0

    # no provisional rows for a run not averaging, nor without the other engine's entry
    shutil.rmtree(results / dataset.RESUME_DIR)
    _bundle(results, fast, {"phase": "flow"})
    assert stage_compare.provisional_engine_agreement(results) == {"rows": [], "profiles": {}}
    shutil.rmtree(results / dataset.RESUME_DIR)
    _bundle(results, fast, engine="lammps")
    assert stage_compare.provisional_engine_agreement(results) == {"rows": [], "profiles": {}}


def test_the_report_drops_figures_of_a_pair_that_is_no_longer_provisional(tmp_path):
    """Once a run is exported its pair is committed: a provisional figure left by an earlier report
    would show the same comparison twice. The report keeps the figures of pairs still in progress
    and every other figure."""
    from validation import sections

    fig = tmp_path / "figures"
    fig.mkdir()
    stale = [fig / f"engine_profiles_paper_en0.7-th26_provisional_yade.{x}" for x in ("png", "csv")]
    other = [fig / "engine_profiles_paper_en0.7-th26.png", fig / "engine_profiles_paper_en0.5-th24_provisional_lammps.png"]
    for f in stale + other:
        f.write_text("x")
    keep = {("paper", "en0.5-th24", "lammps"): {}}
    sections._drop_stale_provisional(tmp_path, keep)
    assert [f.exists() for f in stale] == [False, False] and all(f.exists() for f in other)
    sections._provisional_agreement({"engine_agreement_provisional": {"rows": [], "profiles": {}}}, tmp_path)
    assert other[0].exists() and not other[1].exists()


def test_a_local_run_from_an_older_partial_average_says_which_cg_made_it(tmp_path):
    """`validate --simulate-missing` on a run resumed across a CG change (its first half kept as a
    partial average by an older CG, the snapshots gone as after a stop): the DEM stage records the
    mixed CG code and says so in its source, and its cache key differs from that of profiles made
    by today's code alone (so a later re-coarse-graining is not mistaken for the same result)."""
    from harness import scenarios as sc_mod
    from validation import dataset, stage_dem
    from validation.cache import Cache
    from validation.config import ValidateConfig

    sc = sc_mod.get("en0.7-th26")
    cfg = ValidateConfig(fidelity="paper", engine="yade", dem_root=tmp_path / "runs", results_root=tmp_path / "res")
    rdir = stage_dem.local_run_dir(sc, cfg)
    rdir.parent.mkdir(parents=True)
    shutil.move(_run_dir(tmp_path, 24), rdir)
    prov = {"scenario": sc.id, "engine": "yade", "fidelity": {"name": "paper"}, "steps": 1,
            "effective_scenario": {"lz": 20.0, "sidewalls": False, "n_flowing": 100}}
    (rdir / "provenance.json").write_text(json.dumps(prov))
    (rdir / "status.json").write_text(json.dumps({"status": "ok", "steps": 1}))
    today = stage_dem.dem_stage(Cache(tmp_path / "c1"), sc, cfg)
    assert today["cg_code"] == dataset.cg_code() and today["source"] == "local run"

    c = dataset.reduce_to_chunk(rdir, upto=12, log=lambda m: None)
    meta = json.loads((c.path / chunks.META).read_text())
    (c.path / chunks.META).write_text(json.dumps(dict(meta, cg_code="older")))
    for i in range(12):
        (rdir / "snapshots" / f"snap_{i:06d}.npz").unlink()
    out = stage_dem.dem_stage(Cache(tmp_path / "c2"), sc, cfg)
    assert out["cg_code"] == "mixed:" + ",".join(sorted([dataset.cg_code(), "older"]))
    assert "earlier CG" in out["source"] and out["profile"] is not None
    assert dataset.entry_key(prov, out["cg_code"]) != dataset.entry_key(prov)


def test_the_data_set_says_whether_the_averaging_window_itself_drifts(tmp_path):
    """A flow that passed its steady test and still relaxes drifts through its average. Over the
    averaging window of an energy series (the last 500 of 600 (d/g)^1/2, 0.2 apart): stationary AR(1)
    noise of 2 % gives no detected drift (|drift| within its 90 % half-width); the same noise on a
    10 % ramp over the window gives a drift of ~0.10 beyond its half-width and the verdict drifting."""
    from validation import dataset

    t = np.arange(0.0, 600.0, 0.2)
    noise = ar1(len(t), 0.95, 0.02, np.random.default_rng(3))
    for ramp, detected in ((0.0, False), (0.10, True)):
        ke = 1e4 * (1.0 + noise + ramp * np.clip((t - 100.0) / 500.0, 0.0, None))
        f = tmp_path / f"energy_{ramp}.csv"
        pd.DataFrame({"t": t, "KE": ke, "h": 17.5 + 0 * t, "u_mean": 0 * t, "steps": 0 * t}).to_csv(f, index=False)
        d = dataset.window_drift(pd.read_csv(f), float(t[-1]), 500.0, "paper")
        assert (abs(d["avg_ke_drift"]) > d["avg_ke_drift_ci"]) == detected, d
        if detected:
            assert d["avg_ke_drift"] == pytest.approx(0.10 / 1.05, abs=0.03) and d["avg_window_steady"] is False
            assert d["avg_window_verdict"] == "drifting"  # ~9.5 % shown beyond the 1 % tolerance
        else:
            assert d["avg_window_verdict"] in ("steady", "open")
            # AR(1) with phi = 0.95 at 0.2 apart: tau = 0.2 (1 + phi)/(1 - phi) = 7.8 (d/g)^1/2. Blocking of
            # 2500 samples (64 tau; after a quadratic detrend) falls short of its plateau and underestimates
            # it (median 4.8 over 20 seeds): a positive tau of the right order, not the exact one
            assert 2.0 < d["avg_ke_tau"] < 10.0
    assert dataset.window_drift(None, 600.0, 500.0, "paper")["avg_ke_drift"] is None


def test_the_committed_engine_pairs_name_each_runs_averaging_window():
    """On the committed data set: every row of a pair of engines carries both runs' window verdicts,
    the same as the data-set table's (one computation, `dataset.window_drift`)."""
    from validation import dataset, stage_compare

    ea = stage_compare.committed_engine_agreement()
    assert ea["rows"], "the committed data set has engine pairs (paper and quick en0.7-th26)"
    cat = {(r["level"], r["engine"], r["scenario"]): r["avg_window_verdict"]
           for r in dataset.catalog()["rows"] if r["set"] == "main"}
    for r in ea["rows"]:
        for eng in ("lammps", "yade"):
            assert r[f"window_{eng}"] == cat[(r["level"], eng, r["scenario"])]
            assert r[f"window_{eng}"] in ("steady", "drifting", "open")


def test_the_window_s_slab_series_survives_its_snapshots(tmp_path):
    """A chunk keeps its snapshots' slab profiles, so the export of a window whose first 24 of 40
    snapshots survive only as a chunk still holds all 40 snapshots' series, equal to the series of all
    40 (float32: 7 digits); from it the core u's correlation time is measured: the column's mean
    velocity is an AR(1) of phi = 0.9 per snapshot, 2 (d/g)^1/2 apart (tau = 2 (1 + phi)/(1 - phi) =
    38 (d/g)^1/2), so 40 snapshots hold ~2 tau and blocking cannot reach its plateau."""
    from harness.dem import profiles as slab
    from validation import dataset

    run = _run_dir(tmp_path, 40, phi=0.9)
    whole = slab.slab_series(sorted((run / "snapshots").glob("snap_*.npz")))
    dataset.reduce_to_chunk(run, upto=24, log=lambda m: None)
    for i in range(24):
        (run / "snapshots" / f"snap_{i:06d}.npz").unlink()
    got = dataset.window_series(run)
    assert got["u"].shape == whole["u"].shape == (40, len(whole["z"]))
    np.testing.assert_allclose(got["t"], 100.0 + 2.0 * np.arange(40))
    np.testing.assert_allclose(got["u"], whole["u"], rtol=1e-6, equal_nan=True)
    c = slab.core_series(got)
    assert c["u_converged"] is False and c["u_tau"] > 4.0  # the slow mean velocity shows, underestimated
    # a chunk written before series were kept leaves a gap: no series rather than a partial one
    (next((run / chunks.CHUNK_DIR).iterdir()) / chunks.SERIES).unlink()
    assert dataset.window_series(run) is None


def test_an_export_with_a_stride_coarse_grains_every_kth_snapshot_and_records_it(tmp_path):
    from validation import dataset

    run = _run_dir(tmp_path, 12)
    (run / "provenance.json").write_text(json.dumps({"scenario": "en0.7-th26", "engine": "yade",
                                                     "fidelity": {"name": "paper"},
                                                     "effective_scenario": {"sidewalls": False, "lz": 20.0}}))
    (run / "status.json").write_text(json.dumps({"status": "ok"}))
    with pytest.raises(ValueError, match="stride"):
        dataset.export_run(run, tmp_path / "results", log=lambda m: None, stride=0)
    entry = dataset.export_run(run, tmp_path / "results", log=lambda m: None, stride=3)
    e = dataset.load_entry(tmp_path / "results", "paper", "yade", "en0.7-th26")
    assert e.profiles["w1"].attrs["n_snapshots"] == 4  # snapshots 0, 3, 6, 9 of 12
    assert json.loads((entry / "manifest.json").read_text())["payload"]["snapshot_stride"] == 3
