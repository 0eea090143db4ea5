"""Unit tests of the validation layer: cache integrity, region errors, μ_w fit, claims verdicts."""

import json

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
    assert len(rows) == len(claims.CLAIMS)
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
