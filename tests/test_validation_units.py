"""Unit tests of the validation layer: cache integrity, region errors, μ_w fit, claims verdicts."""

import json
import shutil

import numpy as np
import pytest

from validation import claims, compare
from validation.cache import Cache, stage_key


def test_cache_roundtrip_and_key_mismatch(tmp_path):
    c = Cache(tmp_path)
    k = stage_key(a=1)
    c.put("s", "bvp", k, {"status": "ok", "h": 1.5}, {"profile.csv": "z\n1\n"})
    assert c.get("s", "bvp", k)["payload"]["h"] == 1.5
    assert c.get("s", "bvp", stage_key(a=2)) is None  # code or inputs changed ⇒ recompute
    assert c.status("s", "bvp", stage_key(a=2)) == "stale"


def test_corrupted_file_is_detected(tmp_path):
    c = Cache(tmp_path)
    k = stage_key(a=1)
    d = c.put("s", "bvp", k, {"status": "ok"}, {"profile.csv": "z,nu\n1,0.5\n"})
    (d / "profile.csv").write_text("z,nu\n1,0.9\n")
    assert c.get("s", "bvp", k) is None and c.status("s", "bvp", k) == "corrupt"


def test_corrupted_or_truncated_manifest_is_detected(tmp_path):
    c = Cache(tmp_path)
    k = stage_key(a=1)
    d = c.put("s", "bvp", k, {"status": "ok"})
    (d / "manifest.json").write_text('{"key": "')
    assert c.get("s", "bvp", k) is None and c.status("s", "bvp", k) == "corrupt"


def test_interrupted_put_leaves_no_valid_entry(tmp_path, monkeypatch):
    c = Cache(tmp_path)
    k = stage_key(a=1)
    c.put("s", "x", k, {"v": 1}, {"a.csv": "1\n"})
    import validation.cache as vc

    calls = {"n": 0}
    real = vc.atomic_write_text

    def dying(path, text):
        calls["n"] += 1
        if calls["n"] == 2:  # die after the data file, before the manifest
            raise KeyboardInterrupt
        real(path, text)

    monkeypatch.setattr(vc, "atomic_write_text", dying)
    with pytest.raises(KeyboardInterrupt):
        c.put("s", "x", k, {"v": 2}, {"a.csv": "2\n"})
    assert c.get("s", "x", k) is None  # the old manifest was invalidated first


def test_region_errors_exact_on_constructed_profiles():
    z = np.linspace(0, 20, 401)
    nu = np.where(z < 17.0, 0.55, 0.0)
    dem = {"z": z, "nu": nu, "T": np.ones_like(z), "vx": 2 * z}
    model = {"z": np.linspace(1.5, 17.0, 50), "nu": np.full(50, 0.56), "T": np.full(50, 1.1), "u": 2 * np.linspace(1.5, 17, 50) + 0.5}
    e = compare.region_errors(dem, model)
    assert e["core"]["nu"]["rms"] == pytest.approx(0.01, abs=1e-12)
    assert e["core"]["T"]["mean"] == pytest.approx(0.1, abs=1e-12)
    assert e["core"]["u"]["rms"] == pytest.approx(0.5, abs=1e-9)  # linear u is interpolated exactly
    assert compare.free_surface(z, nu) == pytest.approx(z[z < 17].max())


def test_fit_wall_friction_recovers_slope():
    rng = np.random.default_rng(0)
    z = np.linspace(4, 14, 60)
    theta, h, ly, mu_w = 26.0, 17.0, 22.0, 0.15
    sp = np.tan(np.radians(theta)) - mu_w / ly * (h - z) + rng.normal(0, 1e-3, z.size)
    mu, se = compare.fit_wall_friction(z, sp, theta, h, ly)
    assert abs(mu - mu_w) < 4 * se and se < 0.01


def test_wall_friction_error_counts_the_correlation_of_a_coarse_grained_profile():
    # s/p noise smoothed by a Gaussian kernel of std 1 d on a 0.075 d grid (as the w = 1 d profiles):
    # neighbouring points share their noise. The reported s.e. must match the scatter of mu_w over
    # 300 such profiles; the independent-points formula is 8 x too small here. 35 %: the s.e.
    # of the spread of 300 fits is 4 %; blocking on a core of ~ 4 kernel correlation lengths comes
    # out 16 % low in the median (measured on these seeds).
    theta, h, ly, mu_w = 28.0, 14.3, 66.0, 0.15
    z = np.arange(4.5, 14.5, 0.075)
    k = np.exp(-0.5 * (np.arange(-60, 61) * 0.075) ** 2)
    k /= np.sqrt((k**2).sum())
    rng = np.random.default_rng(3)
    fits = []
    for _ in range(300):
        noise = np.convolve(rng.normal(0, 2e-3, z.size + 120), k, mode="valid")
        sp = np.tan(np.radians(theta)) - mu_w / ly * (h - z) + noise
        fits.append(compare.fit_wall_friction(z, sp, theta, h, ly))
    mus, ses = np.array(fits).T
    assert np.std(mus) == pytest.approx(np.median(ses), rel=0.35)
    assert abs(np.mean(mus) - mu_w) < 4 * np.std(mus) / np.sqrt(len(mus))


def _results_with(bvp_status, alg_status="ok"):
    sc = {}
    for en in (0.5, 0.6, 0.7):
        for th in (24, 26, 28):
            sid = f"en{en}-th{th}"
            sc[sid] = {"scenario": {"id": sid, "en": en, "theta": th, "sidewalls": False},
                       "routes": {"bvp": {"status": bvp_status(en, th)}, "algebraic": {"status": alg_status}},
                       "dem": {"status": "not_run"}}
    return {"scenarios": sc, "existence": []}


def test_claim_existence_verdicts():
    paper = lambda en, th: "ok" if en == 0.5 or th == 24 else "no_steady_state"  # noqa: E731
    assert claims.claim_existence_full(_results_with(paper))["verdict"] == "reproduced"
    none = lambda en, th: "no_steady_state"  # noqa: E731
    assert claims.claim_existence_full(_results_with(none))["verdict"] == "not reproduced"
    assert claims.claim_existence_algebraic(_results_with(none))["verdict"] == "reproduced"


def test_claims_table_has_a_verdict_per_row_even_without_data():
    rows = claims.claims_table({"scenarios": {}})
    # one row per claim function, claim 1a per closure gives one row per (route, closure), the
    # constitutive laws one row per law
    n_closure_rows = 2 * len(claims.EXISTENCE_CLOSURES)
    assert len(rows) == len(claims.CLAIMS) - 2 + n_closure_rows + len(claims.LAW_ROWS)
    assert all(r["verdict"] in claims.VERDICTS for r in rows)
    assert all(r["verdict"] == "not tested" for r in rows)
    json.dumps(rows)


def test_uncomputed_cases_are_not_evidence():
    res = _results_with(lambda en, th: "not_run", alg_status="not_run")
    assert claims.claim_existence_full(res)["verdict"] == "not tested"
    assert claims.claim_existence_algebraic(res)["verdict"] == "not tested"


def test_smoke_level_dem_gives_no_physics_verdict():
    res = _results_with(lambda en, th: "ok")
    res["fidelity"] = "smoke"
    for sc in res["scenarios"].values():
        sc["dem"] = {"status": "not_steady"}
    assert claims.claim_dem_range(res)["verdict"] == "not tested"
    res["fidelity"] = "quick"
    assert claims.claim_dem_range(res)["verdict"] == "not reproduced"


def test_a_crystallized_dem_run_is_evidence_against_a_steady_flow_there():
    res = _results_with(lambda en, th: "ok")
    res["fidelity"] = "paper"
    for sc in res["scenarios"].values():
        sc["dem"] = {"status": "ok"}
    assert claims.claim_dem_range(res)["verdict"] == "reproduced"
    first = next(iter(res["scenarios"].values()))
    first["dem"] = {"status": "ordered"}
    row = claims.claim_dem_range(res)
    assert row["verdict"] == "not reproduced" and "ordered" in row["evidence"]
    # a steady scene variant (another base) is named in the evidence but cannot change the verdict
    res["variant_scenes"] = {"en0.7-th24-base180": {"dem": {"status": "ok"}, "parent": "en0.7-th24",
                                                    "scenario": {"id": "en0.7-th24-base180", "sidewalls": False}}}
    row = claims.claim_dem_range(res)
    assert row["verdict"] == "not reproduced" and "en0.7-th24-base180: ok" in row["evidence"]


# ---------------------------------------------------------------- code hash of a stage
def _pkg(root, files):
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)


def test_code_hash_ignores_docstrings_and_unrelated_modules(tmp_path):
    from validation.cache import module_closure, module_code_hash

    _pkg(tmp_path, {"continuum/__init__.py": "", "continuum/a.py": '"""A."""\nfrom . import b\nX = b.Y\n',
                    "continuum/b.py": '"""B."""\nY = 1\n', "continuum/c.py": '"""C."""\nZ = 2\n'})
    h0 = module_code_hash("continuum.a", root=tmp_path)
    assert set(module_closure(["continuum.a"], root=tmp_path)) == {"continuum", "continuum.a", "continuum.b"}
    (tmp_path / "continuum/c.py").write_text('"""C, edited."""\nZ = 3\n')  # not run by the stage
    (tmp_path / "continuum/b.py").write_text('"""B, a longer docstring."""\n# a comment\nY = 1\n')
    assert module_code_hash("continuum.a", root=tmp_path) == h0
    (tmp_path / "continuum/b.py").write_text('"""B."""\nY = 2\n')  # code the stage runs
    assert module_code_hash("continuum.a", root=tmp_path) != h0


def test_a_route_key_does_not_hash_other_routes():
    from validation.cache import module_closure

    bvp = set(module_closure(["continuum.bvp"]))
    assert "continuum.bvp" in bvp and "continuum.model" in bvp
    assert not any(m.startswith("continuum.relaxation") or m == "continuum.mu_i" for m in bvp)


def test_cached_continuum_result_keeps_basal_stress(tmp_path, monkeypatch):
    from continuum.model import EKTModel
    from continuum.result import SolveResult
    from validation import stage_continuum

    z = np.linspace(1.5, 10, 20)
    prof = {"z": z, "nu": np.full_like(z, 0.5), "s": 0.37 * (10 - z) / 8.5, "u": z, "Q": 0 * z, "T": 0.1 + 0 * z,
            "p": 10 - z}
    calls = []

    def fake(route, model, **opts):
        calls.append(route)
        return SolveResult("ok", "fake", route, model.to_dict(), prof, wall_time_s=0.0)

    monkeypatch.setattr(stage_continuum.route_registry, "solve", fake)
    from validation.config import ValidateConfig

    c = Cache(tmp_path)
    m = EKTModel(en=0.7, theta_deg=26.0)
    cfg = ValidateConfig(log=lambda _: None)
    first = stage_continuum.solve_route(c, "s", "algebraic", "algebraic", m, {}, cfg)
    again = stage_continuum.solve_route(c, "s", "algebraic", "algebraic", m, {}, cfg)
    assert calls == ["algebraic"] and again["cached"]
    for r in (first, again):
        assert r["s_b"] == pytest.approx(0.37)  # the basal shear stress, not a time
        assert 0 <= r["wall_s"] < 60 and r["wall_s"] != r["s_b"]


# ---------------------------------------------------------------- committed DEM data set
def _fake_entry(root, fidelity, sid, nu, T, u, se=0.01, engine="lammps", wall=100.0, steps=1000, real_scene=False,
                **prov_extra):
    """A committed-format entry with flat core profiles of known values (manifest written last);
    with ``real_scene`` its provenance records the scene ``sid`` as ``fidelity`` runs it (else
    100 flowing spheres), so the entry passes the check that it ran the scene it is filed under."""
    import pandas as pd

    from validation import dataset
    from validation.cache import write_manifest

    d = dataset.entry_dir(root, fidelity, engine, sid)
    d.mkdir(parents=True)
    z = np.linspace(0, 30, 301)
    flow = (z > 1.0) & (z < 20.0)
    df = pd.DataFrame({"z": z, "nu": np.where(flow, nu, 0.0), "T": np.where(flow, T, 0.0),
                       "vx": np.where(flow, u, 0.0), "Qz": 0 * z, "p": 20 - z, "s": 0 * z})
    for k in ("nu", "T", "vx", "Qz"):
        df[f"{k}_se"] = se
    names = []
    for _, (_, _, fname) in dataset.WIDTHS.items():
        df.to_csv(d / fname, index=False)
        names.append(fname)
    eff = {"n_flowing": 100}
    if real_scene:
        from harness import scenarios as scn
        from harness.dem import fidelity as fid

        eff = fid.get(fidelity).apply(scn.get(sid)).to_dict()
    prov = {"scenario": sid, "engine": engine, "effective_scenario": eff, "steps": steps, **prov_extra}
    (d / "provenance.json").write_text(json.dumps(prov))
    (d / "status.json").write_text(json.dumps({"status": "ok", "wall_s": wall, "steps": steps}))
    write_manifest(d, dataset.entry_key(prov), {"cg_code": "test"}, names + ["provenance.json", "status.json"])
    return d


def test_committed_entry_is_verified_by_its_manifest(tmp_path):
    from validation import dataset

    d = _fake_entry(tmp_path, "paper", "en0.7-th26", 0.55, 0.1, 8.0)
    e = dataset.load_entry(tmp_path, "paper", "lammps", "en0.7-th26")
    assert e is not None and set(e.profiles) == set(dataset.WIDTHS)
    (d / "profiles_w1.csv").write_text("z,nu\n0,0\n")
    assert dataset.load_entry(tmp_path, "paper", "lammps", "en0.7-th26") is None  # corrupted: not used


def test_the_data_set_table_shows_the_core_every_comparison_uses(tmp_path):
    """Beside the stopping rule's slab values, each entry's row carries h and the core ν, u, T of
    its w = 1 d profile (`harness.dem.agreement.profile_quantities`): flat core values come back,
    h is the last point with ν ≥ half the core value (the flat profile ends below z = 20), and the
    worst relative s.e. is the T core's (0.01 / 0.1)."""
    from validation import dataset

    _fake_entry(tmp_path, "paper", "en0.7-th26", 0.55, 0.1, 8.0)
    (row,) = dataset.catalog(tmp_path)["rows"]
    assert row["cg_nu_core"] == pytest.approx(0.55) and row["cg_T_core"] == pytest.approx(0.1)
    assert row["cg_u_core"] == pytest.approx(8.0) and row["cg_h"] == pytest.approx(19.9)
    assert row["cg_max_core_relse"] == pytest.approx(0.1)
    assert row["cg_code"] == "test" and row["cg_current"] is False  # _fake_entry's code is not today's


def test_legacy_quick_entries_stay_readable():
    from validation import dataset

    e = dataset.load_entry(dataset.RESULTS_DIR, "quick", "yade", "en0.5-th26-base180")
    assert e is not None and e.legacy and e.status["status"] == "ok" and not e.profiles
    assert ("quick", "yade", "en0.5-th26-base180") in dataset.list_entries()


def test_dem_ladder_differences_from_the_paper_level(tmp_path):
    from types import SimpleNamespace

    from validation import stage_cost
    from validation.config import ValidateConfig

    _fake_entry(tmp_path, "paper", "en0.7-th26", 0.55, 0.10, 8.0, se=0.003, wall=3000.0, steps=10**6)
    _fake_entry(tmp_path, "quick", "en0.7-th26", 0.56, 0.12, 7.0, se=0.004, wall=300.0, steps=10**5)
    cfg = ValidateConfig(results_root=tmp_path, dem_root=tmp_path / "none", cache_root=tmp_path / "cache")
    sc = SimpleNamespace(id="en0.7-th26", sidewalls=False, lz=60.0)
    rows = stage_cost.dem_ladder(Cache(tmp_path / "cache"), [sc], ("smoke", "quick", "paper"), cfg)
    q = {r["quantity"]: r for r in rows if r["level"] == "quick"}
    assert q["nu_core"]["difference"] == pytest.approx(0.01)
    assert q["T_core"]["rel_difference"] == pytest.approx(0.2)
    assert q["u_core"]["difference"] == pytest.approx(-1.0)
    assert q["nu_core"]["sigma"] == pytest.approx(0.005)  # (0.003² + 0.004²)^½
    assert q["nu_core"]["wall_s"] == 300.0 and q["nu_core"]["particle_steps"] == 100 * 10**5
    cost = stage_cost.ladder_cost_rows(rows)
    assert [r["value"] for r in cost] == ["quick"] and cost[0]["error"] == pytest.approx(0.2)
    # without runs it continues, a level's cost is its own run's
    assert q["nu_core"]["wall_s_chain"] == 300.0 and q["nu_core"]["particle_steps_chain"] == 100 * 10**5


def test_a_level_averaged_again_from_its_own_end_state_costs_both_runs(tmp_path):
    """A run continued from the end state of a run of the same scene, level and engine is that flow
    continued: the ladder and the cost table count both runs (`harness.dem.cost.chain_cost`); the
    export fills the start's cost in from the committed entry it replaces (matched by end time)."""
    from types import SimpleNamespace

    from validation import dataset, stage_cost
    from validation.config import ValidateConfig

    _fake_entry(tmp_path, "paper", "en0.7-th26", 0.55, 0.10, 8.0, se=0.003, wall=3000.0, steps=10**6)
    start = _fake_entry(tmp_path, "quick", "en0.7-th26", 0.56, 0.12, 7.0, wall=300.0, steps=10**5, t_end=400.0,
                        wall_s=300.0)
    again = {"scenario": "en0.7-th26", "engine": "lammps", "fidelity": {"name": "quick"}, "steps": 4 * 10**4,
             "wall_s": 100.0, "start_from": {"scenario": "en0.7-th26", "fidelity": "quick", "t": 400.0}}
    got = dataset._with_start_cost(again, tmp_path)
    assert (got["chain_steps"], got["chain_wall_s"]) == (14 * 10**4, 400.0)
    assert got["start_from"]["steps"] == 10**5 and "at export" in got["start_from"]["cost_source"]
    # another end time is another run (not the entry's state); another scene is a choice of start, not cost
    assert "chain_steps" not in dataset._with_start_cost(dict(again, start_from={**again["start_from"], "t": 1.0}),
                                                             tmp_path)
    other = dict(again, start_from={**again["start_from"], "scenario": "en0.6-th26"})
    assert dataset._with_start_cost(other, tmp_path) == other  # no such entry: unchanged
    # the ladder and the cost table count the chain; the run's own cost stays in wall_s
    shutil.rmtree(start)
    _fake_entry(tmp_path, "quick", "en0.7-th26", 0.56, 0.12, 7.0, wall=100.0, steps=4 * 10**4,
                chain_steps=14 * 10**4, chain_wall_s=400.0)
    cfg = ValidateConfig(results_root=tmp_path, dem_root=tmp_path / "none", cache_root=tmp_path / "cache")
    sc = SimpleNamespace(id="en0.7-th26", sidewalls=False, lz=60.0)
    rows = stage_cost.dem_ladder(Cache(tmp_path / "cache"), [sc], ("quick", "paper"), cfg)
    q = {r["quantity"]: r for r in rows if r["level"] == "quick"}
    assert q["nu_core"]["wall_s"] == 100.0 and q["nu_core"]["wall_s_chain"] == 400.0
    assert q["nu_core"]["particle_steps_chain"] == 100 * 14 * 10**4
    assert stage_cost.ladder_cost_rows(rows)[0]["wall_s"] == 400.0


# ---------------------------------------------------------------- new claims rows
def _with_errors(ekt_rel, base_rel):
    def regs(rel):
        return {reg: {f: {"rel_rms": rel} for f in ("nu", "u", "T")} for reg in ("base", "core", "top")}

    prof = {"z": [0.0]}
    s = {"scenario": {"id": "x", "en": 0.7, "theta": 26, "sidewalls": False},
         "dem": {"profile": prof, "status": "ok"},
         "routes": {"bvp": {"status": "ok"}, "mu_i": {"status": "ok"}},
         "errors": {"bvp": regs(ekt_rel), "mu_i": regs(base_rel)}}
    return {"scenarios": {"x": s}, "fidelity": "paper"}


def test_claim_ekt_against_baselines():
    assert claims.claim_ekt_beats_baselines(_with_errors(0.05, 0.2))["verdict"] == "reproduced"
    assert claims.claim_ekt_beats_baselines(_with_errors(0.3, 0.2))["verdict"] == "not reproduced"
    r = _with_errors(0.05, 0.2)
    r["scenarios"]["x"]["routes"]["bvp"]["status"] = "no_steady_state"  # not a solution: no evidence
    assert claims.claim_ekt_beats_baselines(r)["verdict"] == "not tested"


def test_claim_dem_boundaries_core():
    r = _with_errors(0.05, 0.2)
    s = r["scenarios"]["x"]
    assert claims.claim_dem_boundaries_core(r)["verdict"] == "not tested"
    s["dem_bc_routes"] = {"bvp (DEM top)": {"status": "ok"}}
    s["dem_bc_errors"] = {"bvp (DEM top)": s["errors"]["bvp"]}
    assert claims.claim_dem_boundaries_core(r)["verdict"] == "reproduced"
    s["dem_bc_errors"] = {"bvp (DEM top)": s["errors"]["mu_i"]}  # 20 % off in the core
    assert claims.claim_dem_boundaries_core(r)["verdict"] == "not reproduced"


def test_claim_dem_boundaries_core_with_calibrated_laws():
    """B2[calibrated]: B2's criterion on the calibrated solves with DEM boundaries, the printed laws'
    best beside it in the evidence; B2's own verdict reads only the printed solves."""
    r = _with_errors(0.05, 0.2)
    s = r["scenarios"]["x"]
    assert claims.claim_dem_boundaries_core_calibrated(r)["verdict"] == "not tested"
    s["dem_bc_routes"] = {"bvp (DEM top)": {"status": "ok"}}
    s["dem_bc_errors"] = {"bvp (DEM top)": s["errors"]["mu_i"]}  # printed: 20 % off in the core
    name = "bvp (calibrated, DEM top+base)"
    s["calibrated"] = {"routes": {name: {"status": "ok"}}, "errors": {name: s["errors"]["bvp"]}}  # 5 %
    row = claims.claim_dem_boundaries_core_calibrated(r)
    assert row["verdict"] == "reproduced" and "printed laws 0.200" in row["evidence"] and "0.050" in row["evidence"]
    assert claims.claim_dem_boundaries_core(r)["verdict"] == "not reproduced"  # the default is untouched
    s["calibrated"]["routes"][name]["status"] = "no_steady_state"  # not a solution: no evidence
    assert claims.claim_dem_boundaries_core_calibrated(r)["verdict"] == "not tested"


def test_report_sections_say_not_yet_computed_without_inputs(tmp_path):
    from validation import sections

    res = {"scenarios": {}, "engine": "lammps"}
    for title, body in (sections.dem_ladder(res, tmp_path), sections.energy_budget(res, tmp_path),
                        sections.top_layer(res, tmp_path), sections.dem_boundaries(res, tmp_path),
                        sections.bvp_vs_fipy_committed(tmp_path, tmp_path),
                        sections.stability(tmp_path, tmp_path / "none.json", tmp_path / "none.md")):
        assert "Not yet computed" in body, title


def test_existence_claim_per_closure_reads_committed_maps(tmp_path):
    """Claim 1a per closure: 'reproduced' only for the paper's exact pattern; gaps are 'not tested'."""
    from validation import claims

    def write(route, closure, ok_cases):
        rows = ["en,theta,status"]
        for en in (0.5, 0.7):
            for th in (24, 26, 28):
                rows.append(f"{en},{th},{'ok' if (en, th) in ok_cases else 'no_steady_state'}")
        (tmp_path / f"existence_{route}_{closure}.csv").write_text("\n".join(rows) + "\n")

    paper = {(0.5, 24), (0.5, 26), (0.5, 28), (0.7, 24)}
    write("bvp", "printed", paper)                        # the paper's pattern exactly
    write("fipy", "printed", paper | {(0.7, 26)})         # one case more: not the claim
    rows = {r["id"]: r for r in claims.claim_existence_per_closure({}, directory=tmp_path)}
    assert rows["1a[bvp, printed]"]["verdict"] == "reproduced"
    assert rows["1a[fipy, printed]"]["verdict"] == "not reproduced"
    assert "0.7, 26" in rows["1a[fipy, printed]"]["why"]
    assert rows["1a[bvp, full_pressure]"]["verdict"] == "not tested"   # no file


def test_baseline_cache_key_follows_the_stored_parameter_sets(tmp_path, monkeypatch):
    """A refit of the baseline parameters must invalidate cached mu_i/ngf solves (data, not code)."""
    from harness import layout
    from validation import stage_continuum

    f = tmp_path / "baseline_params.json"
    f.write_text('{"a": 1}')
    monkeypatch.setattr(layout, "BASELINE_PARAMS", f)
    k1, kb = stage_continuum.route_code("mu_i"), stage_continuum.route_code("bvp")
    f.write_text('{"a": 2}')
    assert stage_continuum.route_code("mu_i") != k1
    assert stage_continuum.route_code("bvp") == kb


def test_energy_oscillation_separates_a_steady_series_from_an_intermittent_one():
    import pandas as pd
    from validation.stage_compare import energy_oscillation

    rng = np.random.default_rng(0)
    t = np.arange(0.0, 400.0, 0.2)
    steady = pd.DataFrame({"t": t, "KE": 1e4 * (1 + 0.05 * rng.standard_normal(t.size)), "h": 15.0})
    # bursts of +60 % KE lasting 20 (d/g)^1/2 every 100: what "intermittent oscillations" means
    burst = 1 + 0.6 * ((t % 100) < 20)
    swings = steady.assign(KE=steady["KE"] * burst, h=15.0 * (1 + 0.02 * burst))
    # a flow accelerating steadily by 50 % over the window: a drift, not an oscillation
    drift = steady.assign(KE=steady["KE"] * (1 + 0.5 * t / 400))
    a, b, c = (energy_oscillation(x, 0.0) for x in (steady, swings, drift))
    # white noise of 5 % per sample averages over 50 samples per block: CV ~ 0.05/sqrt(50) = 0.7 %
    assert a["ke_cv"] < 0.02 and a["n_blocks"] == 39  # 399.8 long: 39 whole blocks, the rest dropped
    assert b["ke_cv"] > 0.2 and b["ke_max_over_min"] > 1.5 and b["h_cv"] > a["h_cv"]
    assert c["ke_cv"] < 0.02 and c["ke_trend"] == pytest.approx(0.5 / 1.25, rel=0.1)
    assert energy_oscillation(steady, 370.0) is None  # fewer than 4 whole blocks: no measure


def test_claim_6b_needs_both_restitutions_and_reads_the_outcome_of_each_run():
    def run(en, cv, status="ok"):
        return {"scenario": f"en{en}-th24-walls10x22", "en": en, "theta": 24.0, "level": "standard",
                "engine": "lammps", "status": status, "oscillation": {"ke_cv": cv, "ke_max_over_min": 1 + 3 * cv}}

    def verdict(*runs):
        return claims.claim_sidewall_oscillation({"sidewall_runs": list(runs)})["verdict"]

    assert verdict(run(0.5, 0.02)) == "not tested"
    assert verdict(run(0.5, 0.02), run(0.7, 0.2)) == "reproduced"
    assert verdict(run(0.5, 0.02), run(0.7, 0.02)) == "not reproduced"
    assert verdict(run(0.5, 0.02), run(0.7, 0.02, "not_steady")) == "reproduced"
    # a crystallized e_n 0.5 flow is not the steady flow the claim names
    row = claims.claim_sidewall_oscillation({"sidewall_runs": [run(0.5, 0.02, "ordered"), run(0.7, 0.2)]})
    assert row["verdict"] == "not reproduced" and "crystallized" in row["evidence"]


def test_a_scenario_variant_with_dem_data_is_drawn_on_its_parent_scene(tmp_path):
    """variant_profiles links a variant (validation/scenarios/variants/<parent>-<suffix>.toml) to
    the longest matrix id it extends, and only when its committed entry has profiles."""
    import shutil

    from validation import dataset

    vdir = tmp_path / "variants"
    vdir.mkdir()
    shutil.copy(dataset.VARIANT_SCENARIOS / "base180.toml", vdir)  # a family: nine variants
    _fake_entry(tmp_path / "results", "paper", "en0.7-th24-base180", 0.57, 0.05, 3.9, real_scene=True)
    got = dataset.variant_profiles(["en0.7-th2", "en0.7-th24", "en0.7-th24-walls"], "paper", ["yade", "lammps"],
                                       tmp_path / "results", vdir)
    assert list(got) == ["en0.7-th24-base180"]  # the other eight variants have no entry
    v = got["en0.7-th24-base180"]
    assert v["parent"] == "en0.7-th24" and v["engine"] == "lammps" and float(v["profile"]["nu"].max()) == 0.57
    assert dataset.variant_profiles(["en0.7-th24"], "quick", ["lammps"], tmp_path / "results", vdir) == {}


def test_a_variant_goes_through_the_scene_stages_apart_from_the_paper_scenes(tmp_path, monkeypatch):
    """A variant with a committed entry gets its DEM compared with the continuum routes; its model
    equals its parent's (only the glued base spheres differ), so the parent's routes are reused,
    and the variant never enters results["scenarios"] (the claims' input)."""
    import shutil

    from harness import scenarios as scn
    from validation import dataset, pipeline
    from validation.cache import Cache
    from validation.config import ValidateConfig

    vdir = tmp_path / "variants"
    vdir.mkdir()
    shutil.copy(dataset.VARIANT_SCENARIOS / "base180.toml", vdir)
    monkeypatch.setattr(dataset.variants, "VARIANT_SCENARIOS", vdir)
    root = tmp_path / "results"
    _fake_entry(root, "paper", "en0.7-th24", 0.58, 0.02, 1.0, real_scene=True)
    _fake_entry(root, "paper", "en0.7-th24-base180", 0.57, 0.05, 3.9, real_scene=True)
    cfg = ValidateConfig(routes=("algebraic",), results_root=root, cache_root=tmp_path / "cache",
                         dem_root=tmp_path / "runs", existence=False, cost=False, jobs=1, log=lambda m: None)
    cache = Cache(cfg.cache_root)
    parent = pipeline._scenario(cache, scn.get("en0.7-th24"), cfg, {"lammps": {}}, True)
    scenes = {"en0.7-th24": parent, "en0.7-th26": {"scenario": {"id": "en0.7-th26"}}}
    got = pipeline._variant_scenes(cache, scenes, cfg, cache_only=False)
    assert list(got) == ["en0.7-th24-base180"] and list(scenes) == ["en0.7-th24", "en0.7-th26"]
    v = got["en0.7-th24-base180"]
    # the variant's base (180 glued spheres, l = 0.16 d) is not its parent's (130, 0.39 d): EKT
    # describes each scene's own base, so the variant's routes are its own, not its parent's
    assert v["parent"] == "en0.7-th24" and "routes_of" not in v
    assert parent["model"]["edge_gap"] > v["model"]["edge_gap"] + 0.2
    assert v["routes"]["algebraic"]["status"] == parent["routes"]["algebraic"]["status"]
    # the errors are the variant's own DEM against its own routes: the fake flows differ in u
    mine, theirs = v["errors"]["algebraic"]["core"]["u"], parent["errors"]["algebraic"]["core"]["u"]
    assert mine["mean"] != pytest.approx(theirs["mean"])
    # the report section sets the variant beside its parent: DEM numbers and both error norms
    from validation import assemble

    out = tmp_path / "report"
    (out / "figures").mkdir(parents=True)
    wall_run = {"scenario": "en0.5-th24-walls10x22-base165", "en": 0.5, "theta": 24.0, "level": "standard",
                "engine": "lammps", "status": "ok", "mu_w": 0.16, "mu_w_se": 0.01,
                "oscillation": {"ke_cv": 0.02, "h_cv": 0.004}}
    title, body = assemble._variant_section({"scenarios": scenes, "variant_scenes": got,
                                             "variant_sidewall_runs": [wall_run]}, out / "figures", out)
    walls = json.loads((out / "variant_sidewalls.json").read_text())
    assert walls == [{"scenario": "en0.5-th24-walls10x22-base165", "en": 0.5, "theta": 24.0, "level": "standard",
                      "engine": "lammps", "status": "ok", "mu_w": 0.16, "mu_w_se": 0.01, "mu_w_szz": None,
                      "mu_w_szz_se": None, "szz_over_p": None, "KE block CV": 0.02, "h block CV": 0.004}]
    dem_rows = json.loads((out / "variant_dem.json").read_text())
    assert [r["scene"] for r in dem_rows] == ["en0.7-th24-base180", "en0.7-th24"]
    assert [round(r["u_core"], 6) for r in dem_rows] == [3.9, 1.0]
    err = {(r["route"], r["region"], r["field"]): r for r in json.loads((out / "variant_errors.json").read_text())}
    row = err[("algebraic", "core", "u")]
    assert row["rel_rms (variant DEM)"] == pytest.approx(mine["rel_rms"])
    assert row["rel_rms (parent DEM)"] == pytest.approx(theirs["rel_rms"])
    assert (out / "figures" / "profiles_en0.7-th24-base180.png").exists() and "en0.7-th24-base180" in body
    # with no entry, a variant is skipped (never simulated by validate)
    shutil.rmtree(dataset.entry_dir(root, "paper", "lammps", "en0.7-th24-base180"))
    assert pipeline._variant_scenes(cache, scenes, cfg, cache_only=False) == {}


def test_claim_3_tests_every_scene_and_names_the_papers_fig5_case():
    """p = f1 T in the dense core: a flow obeying it exactly passes, one with p 40 % above fails;
    the verdict needs every scene, and the row names the outcome at e_n 0.7, 26° (Fig. 5)."""
    import pandas as pd

    from continuum import constitutive as c

    z = np.linspace(0.0, 20.0, 201)
    nu = np.where(z < 3.0, 0.45, np.where(z < 17.0, 0.56, np.where(z < 18.0, 0.3, 0.0)))
    T = np.full_like(z, 0.08)

    def scene(en, th, factor):
        p = factor * c.f1(np.clip(nu, 1e-6, None), en) * T
        p = np.where(z < 3.0, 2.0 * p, p)  # near the base p/(ρ_p T) departs from f1
        prof = pd.DataFrame({"z": z, "nu": nu, "p": p, "T": T})
        return {"scenario": {"id": f"en{en}-th{th:g}", "en": en, "theta": th, "sidewalls": False},
                "dem": {"status": "ok", "profile": prof}}

    good = {"fidelity": "paper", "scenarios": {"a": scene(0.7, 26.0, 1.0)}}
    row = claims.claim_dem_layers(good)
    assert row["verdict"] == "reproduced" and "passes (core 0.00)" in row["why"]
    both = {"fidelity": "paper", "scenarios": {"a": scene(0.7, 26.0, 1.0), "b": scene(0.5, 26.0, 1.4)}}
    row = claims.claim_dem_layers(both)
    assert row["verdict"] == "not reproduced" and "core 0.40" in row["evidence"] and "passes" in row["why"]


def test_claim_5_names_the_sidewall_runs_that_gave_no_profile():
    runs = [{"scenario": "en0.7-th24-walls10x22", "level": "standard", "engine": "lammps", "status": "ordered"}]
    row = claims.claim_wall_friction({"fidelity": "paper", "sidewall_runs": runs, "wall_fits": []})
    assert row["verdict"] == "not tested" and "en0.7-th24-walls10x22 (standard, lammps): ordered" in row["evidence"]
    assert claims.claim_wall_friction({"fidelity": "paper"})["evidence"] == "no sidewall DEM run"
    fit = {"scenario": "en0.5-th26-walls10x22", "mu_w": 0.16, "mu_w_se": 0.01}
    assert claims.claim_wall_friction({"fidelity": "paper", "sidewall_runs": runs, "wall_fits": [fit]})["verdict"] == \
        "reproduced"


def test_claim_5_needs_one_mu_w_for_every_scene_within_errors():
    # each value near 0.15 (within 0.03) but 0.13 and 0.17 are 4 s.e. apart (s.e. 0.005):
    # chi^2 = 32 on 1 dof, p ~ 1e-8 < 0.01, so "independent of e_n and theta" fails
    fits = [{"scenario": "a", "mu_w": 0.13, "mu_w_se": 0.005}, {"scenario": "b", "mu_w": 0.17, "mu_w_se": 0.005}]
    row = claims.claim_wall_friction({"fidelity": "paper", "sidewall_runs": [], "wall_fits": fits})
    assert row["verdict"] == "not reproduced" and "differs between scenes beyond its errors" in row["evidence"]
    # the same values with s.e. 0.02 are one constant (chi^2 = 2, p = 0.16) and near 0.15: reproduced
    fits = [dict(f, mu_w_se=0.02) for f in fits]
    row = claims.claim_wall_friction({"fidelity": "paper", "sidewall_runs": [], "wall_fits": fits})
    assert row["verdict"] == "reproduced" and "one μ_w for every e_n and θ within errors" in row["evidence"]


def test_sidewall_variants_are_named_in_claims_5_and_6b_but_never_counted():
    """A variant's μ_w or oscillation outcome is evidence shown beside the claim; the verdict is
    the main set's alone (a variant answers a side question, it does not stand in for a scene)."""
    main = [{"scenario": "en0.7-th24-walls10x22", "level": "standard", "engine": "lammps", "status": "ordered"}]
    var = {"scenario": "en0.5-th24-walls10x66-base495", "en": 0.5, "theta": 24.0, "level": "standard",
           "engine": "lammps", "status": "ok", "mu_w": 0.151, "mu_w_se": 0.004,
           "oscillation": {"ke_cv": 0.02, "ke_max_over_min": 1.06}}
    row = claims.claim_wall_friction({"fidelity": "paper", "sidewall_runs": main, "wall_fits": [],
                                      "variant_sidewall_runs": [var]})
    assert row["verdict"] == "not tested"
    assert "scene variants (not counted): en0.5-th24-walls10x66-base495 (standard, lammps, ok): μ_w = 0.151 ± 0.004" \
        in row["evidence"]
    main6 = [dict(main[0], en=0.7, theta=24.0)]
    row = claims.claim_sidewall_oscillation({"sidewall_runs": main6, "variant_sidewall_runs": [var]})
    assert row["verdict"] == "not tested"  # the main set has no e_n 0.5 run at 24 deg; the variant does not count
    assert "en0.5-th24-walls10x66-base495 (standard, lammps): ok → steady" in row["evidence"]


def test_wall_fit_on_sigma_zz_recovers_mu_w_when_normal_stresses_differ():
    # A sidewall profile that obeys eq. 51 in s/sigma_zz (the momentum balances' normal stress) with
    # mu_w = 0.15, while p = sigma_zz / 1.05 (normal-stress differences as in DEM): the printed fit on
    # s/p with intercept tan(theta) is pulled far off; the fit on s/sigma_zz recovers 0.15 (no noise:
    # to the fit's rounding, 1e-9).
    import pandas as pd

    from validation import stage_compare

    theta, ly, mu_w = 28.0, 66.0, 0.15
    z = np.linspace(0.0, 20.0, 401)
    nu = np.where(z < 14.5, 0.54, 0.0)
    h = compare.free_surface(z, nu)
    szz = 0.54 * np.cos(np.radians(theta)) * np.clip(h - z, 0, None)
    s = szz * (np.tan(np.radians(theta)) - mu_w / ly * (h - z))
    prof = pd.DataFrame({"z": z, "nu": nu, "s": s, "szz": szz, "p": szz / 1.05})
    sc = type("Sc", (), {"id": "x", "en": 0.5, "theta": theta, "ly": ly})()
    f = stage_compare.wall_fit(sc, {"profile": prof})
    assert f["mu_w_szz"] == pytest.approx(mu_w, abs=1e-9)
    assert f["szz_over_p"] == pytest.approx(1.05)
    assert f["mu_w"] < 0.0  # s/p = 1.05 x (tan theta - ...) lies above tan theta in the core


def test_two_windows_of_the_same_flow_are_compared_in_units_of_their_errors(tmp_path):
    """A named set's entry repeating a main entry (same level, engine, scene: another averaging window
    of the same flow) is compared with it quantity by quantity, z = Δ/(se_main² + se_repeat²)^½."""
    from validation import dataset, stage_compare

    _fake_entry(tmp_path, "paper", "en0.7-th26", 0.55, 0.10, 8.0, se=0.003, t_end=1516.0)
    _fake_entry(tmp_path / dataset.VARIANTS_DIR / "earlier_window", "paper", "en0.7-th26", 0.56, 0.10, 8.0,
                se=0.004, t_end=886.0)
    _fake_entry(tmp_path / dataset.VARIANTS_DIR / "other", "paper", "en0.6-th26", 0.5, 0.1, 8.0)  # no main entry
    # a copy of the main entry itself (kept before its run was averaged again) is no repeat
    _fake_entry(tmp_path, "paper", "en0.6-th28", 0.54, 0.15, 9.0, t_end=1000.0)
    _fake_entry(tmp_path / dataset.VARIANTS_DIR / "earlier_window", "paper", "en0.6-th28", 0.54, 0.15, 9.0,
                t_end=1000.0)
    rows = stage_compare.window_repeats(tmp_path)["rows"]
    assert {(r["set"], r["scenario"]) for r in rows} == {("earlier_window", "en0.7-th26")}
    nu = next(r for r in rows if r["quantity"] == "nu_core")
    assert (nu["main"], nu["repeat"]) == pytest.approx((0.55, 0.56))
    assert nu["z"] == pytest.approx(-0.01 / 0.005)  # (0.003² + 0.004²)^½ = 0.005
    # all windows of the flow together: sd of 0.55, 0.56 is 0.00707; rms of the s.e. (0.003, 0.004) 0.00354
    (sp,) = [r for r in stage_compare.window_repeats(tmp_path)["spread"] if r["quantity"] == "nu_core"]
    assert sp["n_windows"] == 2 and sp["sd_between"] == pytest.approx(0.01 / 2**0.5)
    assert sp["se_rms"] == pytest.approx((12.5e-6) ** 0.5) and sp["ratio"] == pytest.approx(2.0)


def test_profile_figure_draws_only_steady_routes_and_predicted_fields(tmp_path):
    """A route without a steady state is named in the caption, not drawn; the baselines (no T)
    are drawn only in the ν and u panels (read back from the figure's CSV)."""
    import pandas as pd

    from validation import figures

    z = np.linspace(1.5, 20, 50)
    prof = {"z": z, "nu": 0.5 + 0 * z, "T": 0.1 + 0 * z, "u": z}
    dem = {"z": z, "nu": 0.5 + 0 * z, "T": 0.1 + 0 * z, "vx": z}
    png = tmp_path / "p.png"
    figures.plot_profiles(png, "t", dem, {"bvp": prof, "fipy": prof, "mu_i": {**prof, "T": 0 * z}},
                          statuses={"bvp": "ok", "fipy": "no_steady_state", "mu_i": "ok"})
    df = pd.read_csv(png.with_suffix(".csv"))
    assert set(df.source) == {"DEM", "bvp", "mu_i"}  # fipy not drawn
    assert set(df[df.source == "mu_i"].field) == {"nu", "u"}
    assert set(df[df.source == "bvp"].field) == {"nu", "T", "u"}


def test_figures_are_linked_or_embedded_on_request(tmp_path, monkeypatch):
    from validation import report

    png = tmp_path / "figures" / "f.png"
    png.parent.mkdir()
    png.write_bytes(b"\x89PNG fake")
    assert "src='figures/f.png'" in report.figure_html(png, "c", tmp_path)
    monkeypatch.setattr(report, "EMBED_FIGURES", True)  # --self-contained
    assert "src='data:image/png;base64," in report.figure_html(png, "c", tmp_path)
