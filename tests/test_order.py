"""The layering order parameter (harness.dem.order) and the lifecycle's ``ordered`` verdict.

Heights here are synthetic: these tests are about the order parameter and the lifecycle's
decision, not about an engine (the LAMMPS integration tests check the engine's end states)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from harness.dem import order
from harness.dem.engine import Engine, SegmentResult


def layered(n, spacing, noise, rng, z0=1.5, depth=16.0):
    """n centres on planes ``spacing`` apart from z0, jittered by a Gaussian of width ``noise``."""
    planes = z0 + spacing * np.arange(int(depth / spacing))
    return rng.choice(planes, n) + rng.normal(0.0, noise, n)


@given(seed=st.integers(0, 10_000), n=st.integers(500, 4000))
@settings(max_examples=40, deadline=None)
def test_uncorrelated_heights_are_not_ordered(seed, n):
    # N independent uniform heights: |<exp(ikz)>| ~ Rayleigh of mean (pi/4N)^1/2 <= 0.04, so its
    # maximum over 161 spacings stays far below 0.5 (P(> 0.15) < 161 exp(-0.15^2 N) < 1e-3 at N = 500
    # core spheres of the ~ 70 % of n that fall in the core).
    z = np.random.default_rng(seed).uniform(0.5, 18.0, n)
    lay = order.layering(z)
    assert 0.0 <= lay.psi < 0.2 and not lay.ordered


@given(seed=st.integers(0, 10_000), spacing=st.floats(0.8, 1.1), noise=st.floats(0.0, 0.08))
@settings(max_examples=40, deadline=None)
def test_planes_are_ordered_and_their_spacing_is_found(seed, spacing, noise):
    # Gaussian jitter s: psi = exp(-(2 pi s / a)^2 / 2) >= exp(-0.5 (2 pi 0.08 / 0.8)^2) = 0.82.
    z = layered(3000, spacing, noise, np.random.default_rng(seed))
    lay = order.layering(z)
    assert lay.ordered and lay.psi > 0.75
    # the grid step of a is 0.0025 d; the peak's width ~ a^2 / depth = 0.07 d
    assert lay.spacing == pytest.approx(spacing, abs=0.01)


def test_jitter_reduces_psi_as_a_gaussian_debye_waller_factor():
    rng = np.random.default_rng(3)
    for s in (0.05, 0.1, 0.15):
        lay = order.layering(layered(20000, 0.9, s, rng))
        expect = math.exp(-0.5 * (2 * math.pi * s / 0.9) ** 2)
        assert lay.psi == pytest.approx(expect, abs=0.03)  # sampling noise ~ (1/N)^1/2 = 0.007


def test_the_layering_next_to_the_base_and_the_surface_does_not_count():
    rng = np.random.default_rng(1)
    wall = layered(800, 0.9, 0.02, rng, z0=1.5, depth=2.5)  # ordered only within 3 d of the base
    bulk = rng.uniform(1.0, 18.0, 2500)
    assert order.layering(np.concatenate([wall, bulk])).psi < 0.2


def test_too_few_core_spheres_give_no_verdict_and_bad_heights_a_clear_error():
    lay = order.layering(np.array([1.0, 2.0, 3.0]))
    assert not lay.ordered and lay.n_core < order.MIN_CORE
    assert order.layering(np.zeros(0)).n_core == 0
    with pytest.raises(ValueError, match="non-finite"):
        order.layering(np.array([1.0, np.nan] * 100))


def test_ordered_since_needs_consecutive_checks():
    s = [dict(t=10, ordered=True), dict(t=20, ordered=False), dict(t=30, ordered=True)]
    assert order.ordered_since(s) is None
    s.append(dict(t=40, ordered=True))
    assert order.ordered_since(s) == 30
    assert order.ordered_since([]) is None


class LayeringEngine(Engine):
    """A stand-in engine for the lifecycle's decision: flows at constant KE and writes end-state
    heights that are disordered before ``t_order`` and layered after it."""

    name = "stub"
    checkpoint_suffix = ".ckpt"
    script_name = "script.txt"

    def __init__(self, t_order: float):
        self.t_order = t_order
        self.rng = np.random.default_rng(0)

    def available(self):
        return True

    def version(self):
        return "stub 1"

    def write_script(self, path, scenario, fidelity_name, contact):
        Path(path).write_text("stub")
        return "0" * 64

    def run_segment(self, script, control, workdir, log_path, timeout_s=None, on_progress=None):
        t0 = json.loads(Path(control["load"]).read_text())["t"] if control["action"] == "continue" else 0.0
        t1 = float(control["t_end"])
        ts = np.linspace(t0, t1, 11)[1:]
        rows = ["t,KE,h,u_mean,steps"] + [f"{t},{100.0},{15.0},{3.0},{int(t * 100)}" for t in ts]
        Path(control["energy_csv"]).write_text("\n".join(rows) + "\n")
        Path(control["save"]).write_text(json.dumps({"t": t1}))
        if control.get("end_z"):
            z = (layered(3000, 0.9, 0.03, self.rng) if t1 > self.t_order else self.rng.uniform(0.5, 17.0, 3000))
            np.save(control["end_z"], z)
        status = dict(ok=True, t=t1, iter=int(t1 * 100), steps=int((t1 - t0) * 100), wall_s=0.01,
                      steps_per_s=1e4, stop="t_end" if control.get("stop_ke") is None else "ke_below")
        Path(control["status_json"]).write_text(json.dumps(status))
        return SegmentResult(True, None, "", status, 0, 0.01)


def test_a_run_that_crystallizes_is_stopped_and_classified_ordered(tmp_path):
    from harness.dem import fidelity as fid_mod
    from harness.dem.lifecycle import run_scenario

    fid = fid_mod.get("smoke").with_(settle_t_max=1.0, segment_t=2.0, flow_t_min=4.0, flow_t_max=40.0,
                                     steady_window=4.0)
    r = run_scenario("en0.7-th24", fid, root=tmp_path, engine=LayeringEngine(t_order=7.0), progress=False)
    assert r.status == "ordered", r.message
    assert r.layering["ordered"] and r.layering["psi"] > 0.8
    # flow checks at t = 3, 5, 7 are disordered; 9 and 11 are the two consecutive ordered ones
    assert r.layering["t_ordered"] == pytest.approx(9.0)
    assert r.n_snapshots == 0 and "crystallized" in r.message
    prov = json.loads((Path(r.result_dir) / "provenance.json").read_text())
    assert prov["status"] == "ordered" and len(prov["layering"]) == 5 and prov["t_ordered"] == pytest.approx(9.0)
    assert not list((Path(r.result_dir) / "segments").glob("*.end_z.npy"))  # read, recorded, removed


def test_a_disordered_run_is_not_called_ordered(tmp_path):
    from harness.dem import fidelity as fid_mod
    from harness.dem.lifecycle import run_scenario

    fid = fid_mod.get("smoke").with_(settle_t_max=1.0, segment_t=2.0, flow_t_min=4.0, flow_t_max=10.0,
                                     steady_window=4.0, avg_t_min=2.0, avg_t_max=2.0)
    r = run_scenario("en0.7-th24", fid, root=tmp_path, engine=LayeringEngine(t_order=1e9), progress=False)
    assert r.status != "ordered" and r.layering and not r.layering["ordered"]


def test_an_ordered_run_is_exported_without_profiles_and_listed_in_the_catalog(tmp_path):
    """dem-export keeps an ordered run (records, series, verdicts with the layering checks) and
    the report's catalog lists it under its variant set, with its layering series."""
    from harness.dem import fidelity as fid_mod
    from harness.dem.lifecycle import run_scenario
    from validation import dem_dataset, stage_compare

    fid = fid_mod.get("smoke").with_(settle_t_max=1.0, segment_t=2.0, flow_t_min=4.0, flow_t_max=40.0,
                                     steady_window=4.0)
    r = run_scenario("en0.7-th24", fid, root=tmp_path / "runs", engine=LayeringEngine(t_order=7.0), progress=False)
    assert r.status == "ordered"
    dest = tmp_path / "results" / dem_dataset.VARIANTS_DIR / "from_rest"
    entry = dem_dataset.export_run(r.result_dir, dest, log=lambda m: None)
    assert not list(entry.glob("profiles_*.csv"))
    v = json.loads((entry / "verdicts.json").read_text())
    assert v["status"] == "ordered" and v["t_ordered"] == pytest.approx(9.0) and len(v["layering"]) == 5
    cat = dem_dataset.catalog(tmp_path / "results")
    (row,) = cat["rows"]
    assert row["set"] == "from_rest" and row["status"] == "ordered" and row["psi_z"] > 0.8
    (series,) = cat["layering"].values()
    assert series["psi"][-1] > 0.8 > series["psi"][0] and len(series["t_ke"]) > 0
    # one engine only: no engine-agreement rows, and no error
    assert stage_compare.committed_engine_agreement(tmp_path / "results") == {"rows": [], "cost": []}


def test_a_run_without_snapshots_that_is_not_ordered_is_refused(tmp_path):
    from validation import dem_dataset

    d = tmp_path / "run"
    d.mkdir()
    (d / "provenance.json").write_text(json.dumps({"scenario": "en0.7-th24", "engine": "lammps",
                                                   "fidelity": {"name": "paper"}}))
    (d / "status.json").write_text(json.dumps({"status": "ok"}))
    with pytest.raises(ValueError, match="no snapshots"):
        dem_dataset.export_run(d, tmp_path / "results", log=lambda m: None)


def test_a_crystallized_run_is_no_start_for_a_continuation(tmp_path):
    from harness.dem import fidelity as fid_mod
    from harness.dem.lifecycle import run_scenario

    fid = fid_mod.get("smoke").with_(settle_t_max=1.0, segment_t=2.0, flow_t_min=4.0, flow_t_max=40.0,
                                     steady_window=4.0)
    eng = LayeringEngine(t_order=7.0)
    assert run_scenario("en0.7-th24", fid, root=tmp_path, engine=eng, progress=False).status == "ordered"
    r = run_scenario("en0.6-th24", fid, root=tmp_path, engine=eng, progress=False, start_from=("en0.7-th24", fid.name))
    assert r.status == "invalid_input" and "crystallized" in r.message
