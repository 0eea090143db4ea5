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
    # N independent uniform heights: |<exp(ikz)>| is Rayleigh with P(> x) = exp(-N x^2); n = 500
    # puts N ~ 300 in the core, so even over 161 spacings P(max > 0.2) < 161 exp(-0.2^2 300) = 1e-3.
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
    wall = layered(1500, 0.9, 0.02, rng, z0=1.5, depth=2.5)  # ordered only within 3 d of the base
    z = np.concatenate([wall, rng.uniform(1.0, 18.0, 2500)])
    assert order.layering(z).psi < 0.2
    # the same heights with the core reaching down to the base: the wall layers dominate
    assert order.layering(z, base_top=-2.0).psi > 0.4


def test_too_few_core_spheres_give_no_verdict_and_bad_heights_a_clear_error():
    lay = order.layering(np.array([1.0, 2.0, 3.0]))
    assert not lay.ordered and lay.n_core < order.MIN_CORE
    assert order.layering(np.zeros(0)).n_core == 0
    with pytest.raises(ValueError, match="non-finite"):
        order.layering(np.array([1.0, np.nan] * 100))


def test_ordered_since_needs_consecutive_checks_over_a_time_span():
    s = [dict(t=10, ordered=True), dict(t=20, ordered=False), dict(t=30, ordered=True)]
    assert order.ordered_since(s) is None
    s.append(dict(t=40, ordered=True))
    assert order.ordered_since(s, span=0.0) == 30  # two consecutive checks
    assert order.ordered_since(s) is None  # 10 < ORDERED_SPAN = 30
    s += [dict(t=50, ordered=True), dict(t=60, ordered=True)]
    assert order.ordered_since(s) == 30  # 30 ... 60 all ordered
    assert order.ordered_since([]) is None
    assert order.ordered_since([dict(t=0, ordered=True), dict(t=100, ordered=True)], checks=3) is None


def ordering_fidelity():
    """Stand-in lifecycle settings: segments of 2 (d/g)^1/2, room for the ordered span (30) in
    either the flow or the averaging phase, and an averaging tolerance no run reaches early."""
    from harness.dem import fidelity as fid_mod

    return fid_mod.get("smoke").with_(settle_t_max=1.0, segment_t=2.0, flow_t_min=4.0, flow_t_max=80.0,
                                      steady_window=4.0, avg_t_max=80.0, avg_tol=1e-6)


class LayeringEngine(Engine):
    """A stand-in engine for the lifecycle's decision: flows at constant KE and writes end-state
    heights that are disordered before ``t_order`` and layered after it."""

    name = "stub"
    checkpoint_suffix = ".ckpt"
    script_name = "script.txt"

    def __init__(self, t_order: float, t_melt: float = math.inf, t_reorder: float = math.inf):
        self.t_order, self.t_melt, self.t_reorder = t_order, t_melt, t_reorder
        self.rng = np.random.default_rng(0)

    def layered_at(self, t: float) -> bool:
        """Ordered in (t_order, t_melt] and again after t_reorder."""
        return self.t_order < t <= self.t_melt or t > self.t_reorder

    def available(self):
        return True

    def version(self):
        return "stub 1"

    def write_script(self, path, scenario, fidelity_name, contact):
        Path(path).write_text("stub")
        return "0" * 64

    def run_segment(self, script, control, workdir, log_path, timeout_s=None, on_progress=None):
        self.actions = getattr(self, "actions", []) + [control["action"]]
        t0 = {"continue": lambda: json.loads(Path(control["load"]).read_text())["t"],
              "import": lambda: float(control["state_t"])}.get(control["action"], lambda: 0.0)()
        t1 = float(control["t_end"])
        ts = np.linspace(t0, t1, 11)[1:]
        rows = ["t,KE,h,u_mean,steps"] + [f"{t},{100.0},{15.0},{3.0},{int(t * 100)}" for t in ts]
        Path(control["energy_csv"]).write_text("\n".join(rows) + "\n")
        Path(control["save"]).write_text(json.dumps({"t": t1}))
        if control.get("end_z"):
            z = (layered(3000, 0.9, 0.03, self.rng) if self.layered_at(t1) else self.rng.uniform(0.5, 17.0, 3000))
            np.save(control["end_z"], z)
        status = dict(ok=True, t=t1, iter=int(t1 * 100), steps=int((t1 - t0) * 100), wall_s=0.01,
                      steps_per_s=1e4, stop="t_end" if control.get("stop_ke") is None else "ke_below")
        Path(control["status_json"]).write_text(json.dumps(status))
        return SegmentResult(True, None, "", status, 0, 0.01)


def test_a_run_that_crystallizes_is_stopped_and_classified_ordered(tmp_path):
    from harness.dem.run import run_scenario

    fid = ordering_fidelity()
    r = run_scenario("en0.7-th24", fid, root=tmp_path, engine=LayeringEngine(t_order=7.0), progress=False)
    assert r.status == "ordered", r.message
    assert r.layering["ordered"] and r.layering["psi"] > 0.8
    # checks every 2 from t = 3: 3, 5, 7 disordered, ordered from 9; called once 9 ... 39 spans 30
    assert r.layering["t_ordered"] == pytest.approx(9.0) and r.layering["t"] == pytest.approx(39.0)
    assert "crystallized" in r.message
    prov = json.loads((Path(r.result_dir) / "provenance.json").read_text())
    assert prov["status"] == "ordered" and len(prov["layering"]) == 19 and prov["t_ordered"] == pytest.approx(9.0)
    assert not list((Path(r.result_dir) / "segments").glob("*.end_z.npy"))  # read, recorded, removed


def test_a_disordered_run_is_not_called_ordered(tmp_path):
    from harness.dem import fidelity as fid_mod
    from harness.dem.run import run_scenario

    fid = fid_mod.get("smoke").with_(settle_t_max=1.0, segment_t=2.0, flow_t_min=4.0, flow_t_max=10.0,
                                     steady_window=4.0, avg_t_min=2.0, avg_t_max=2.0)
    r = run_scenario("en0.7-th24", fid, root=tmp_path, engine=LayeringEngine(t_order=1e9), progress=False)
    assert r.status != "ordered" and r.layering and not r.layering["ordered"]


def test_an_ordered_run_is_exported_without_profiles_and_listed_in_the_catalog(tmp_path):
    """dem-export keeps an ordered run (records, series, verdicts with the layering checks) and
    the report's catalog lists it under its variant set, with its layering series."""
    from harness.dem.run import run_scenario
    from validation import dataset, stage_compare

    fid = ordering_fidelity()
    r = run_scenario("en0.7-th24", fid, root=tmp_path / "runs", engine=LayeringEngine(t_order=7.0), progress=False)
    assert r.status == "ordered"
    dest = tmp_path / "results" / dataset.VARIANTS_DIR / "from_rest"
    entry = dataset.export_run(r.result_dir, dest, log=lambda m: None)
    assert not list(entry.glob("profiles_*.csv"))
    v = json.loads((entry / "verdicts.json").read_text())
    assert v["status"] == "ordered" and v["t_ordered"] == pytest.approx(9.0) and len(v["layering"]) == 19
    cat = dataset.catalog(tmp_path / "results")
    (row,) = cat["rows"]
    assert row["set"] == "from_rest" and row["status"] == "ordered" and row["psi_z"] > 0.8
    (series,) = cat["layering"].values()
    assert series["psi"][-1] > 0.8 > series["psi"][0] and len(series["t_ke"]) > 0
    # one engine only: no engine-agreement rows, and no error
    assert stage_compare.committed_engine_agreement(tmp_path / "results") == {"rows": [], "cost": [], "profiles": {}}


def test_a_run_without_snapshots_that_is_not_ordered_is_refused(tmp_path):
    from validation import dataset

    d = tmp_path / "run"
    d.mkdir()
    (d / "provenance.json").write_text(json.dumps({"scenario": "en0.7-th24", "engine": "lammps",
                                                   "fidelity": {"name": "paper"}}))
    (d / "status.json").write_text(json.dumps({"status": "ok"}))
    with pytest.raises(ValueError, match="no snapshots"):
        dataset.export_run(d, tmp_path / "results", log=lambda m: None)


def test_a_crystallized_run_is_no_start_for_a_continuation(tmp_path):
    from harness.dem.run import run_scenario

    fid = ordering_fidelity()
    eng = LayeringEngine(t_order=7.0)
    assert run_scenario("en0.7-th24", fid, root=tmp_path, engine=eng, progress=False).status == "ordered"
    r = run_scenario("en0.6-th24", fid, root=tmp_path, engine=eng, progress=False, start_from=("en0.7-th24", fid.name))
    assert r.status == "invalid_input" and "crystallized" in r.message


class Exporter(LayeringEngine):
    """A source engine that can hand its end state to another engine."""

    name = "src"

    def export_state(self, checkpoint, out, workdir):
        t = json.loads(Path(checkpoint).read_text())["t"]
        np.savez(out, pos=np.zeros((1, 3)), vel=np.zeros((1, 3)), omega=np.zeros((1, 3)), fixed=np.zeros(1, bool))
        return {"t": t, "step": int(t * 100)}


class Importer(LayeringEngine):
    """A target engine that imports states; its first segment can be made to time out."""

    name = "dst"
    imports_state = True

    def __init__(self, fail_first: bool):
        super().__init__(t_order=1e9)
        self.fail_first = fail_first

    def run_segment(self, script, control, workdir, log_path, timeout_s=None, on_progress=None):
        if self.fail_first:
            self.fail_first = False
            return SegmentResult(False, "timeout", "killed", {}, None, 0.0)
        return super().run_segment(script, control, workdir, log_path, timeout_s, on_progress)


def test_a_cross_engine_start_killed_in_its_first_segment_resumes_from_the_imported_state(tmp_path):
    from harness.dem.run import run_scenario

    fid = ordering_fidelity().with_(flow_t_max=6.0, avg_t_min=2.0, avg_t_max=2.0)
    src = run_scenario("en0.7-th26", fid, root=tmp_path, engine=Exporter(t_order=1e9), progress=False)
    assert src.status in ("ok", "not_steady"), src.message
    t_src = json.loads((Path(src.result_dir) / "state.json").read_text())["t"]
    first = run_scenario("en0.7-th26", fid, root=tmp_path, engine=Importer(fail_first=True), progress=False,
                         start_from=("en0.7-th26", fid.name), start_engine=Exporter(t_order=1e9))
    assert first.status == "failed" and first.failure == "timeout"
    again = Importer(fail_first=False)
    r = run_scenario("en0.7-th26", fid, root=tmp_path, engine=again, progress=False)  # no start given again
    assert r.status in ("ok", "not_steady"), r.message
    assert again.actions[0] == "import"  # not a fresh build from rest
    prov = json.loads((Path(r.result_dir) / "provenance.json").read_text())
    assert prov["start_from"]["engine"] == "src" and prov["t_tilt"] == pytest.approx(t_src) and prov["resumes"] == 1


def test_a_run_watched_past_its_ordering_reports_the_episodes_and_the_melting(tmp_path):
    """With past_ordering the run keeps flowing after its first ordering (t = 9, called at 39)
    for 60 more (d/g)^1/2, to t = 69, and reports the episodes since 9: ordered until the check at
    51, disordered from the check at 53 to the one at 61, ordered again from 63 (a check's state
    holds until the next check): 44 + 6 of 60 ordered."""
    from harness.dem.run import run_scenario

    fid = ordering_fidelity()
    eng = LayeringEngine(t_order=7.0, t_melt=51.0, t_reorder=61.0)
    r = run_scenario("en0.7-th24", fid, root=tmp_path, engine=eng, progress=False, past_ordering=60.0)
    assert r.status == "ordered", r.message
    prov = json.loads((Path(r.result_dir) / "provenance.json").read_text())
    assert prov["past_ordering"] == 60.0 and prov["t_first_ordered"] == pytest.approx(9.0)
    assert prov["t_end"] == pytest.approx(69.0)
    it = prov["intermittency"]
    assert it["ordered_episodes"] == pytest.approx([44.0, 6.0]) and it["disordered_episodes"] == pytest.approx([10.0])
    assert it["fraction_ordered"] == pytest.approx(50 / 60) and it["melted_again"]
    assert "it melted again" in r.message and "83 %" in r.message
    # a start from an ordered run is allowed when it is to be watched, refused otherwise
    w = run_scenario("en0.6-th24", fid, root=tmp_path, engine=eng, progress=False,
                     start_from=("en0.7-th24", fid.name), past_ordering=10.0)
    assert w.status != "invalid_input", w.message


def test_past_ordering_is_checked():
    from harness.dem.run import run_scenario

    r = run_scenario("en0.7-th24", ordering_fidelity(), root="/nonexistent", engine=LayeringEngine(7.0),
                     progress=False, past_ordering=-1.0)
    assert r.status == "invalid_input" and "past_ordering must be a finite time >= 0" in r.message
