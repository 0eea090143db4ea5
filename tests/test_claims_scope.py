"""The paper's claims are judged on the paper's scenes at paper level, and nothing else moves them.

Synthetic sweep results (the shape `validation.pipeline` produces) of the nine paper scenes;
a scene beyond the paper (a user's, a scene variant) is added with evidence that *would* flip
a verdict if it were counted, and every verdict must stay as it was.
"""

from __future__ import annotations

import copy

import pytest

from validation import claims

PAPER = [(en, th) for en in (0.5, 0.6, 0.7) for th in (24, 26, 28)]


def _regs(rel):
    return {reg: {f: {"rel_rms": rel} for f in ("nu", "u", "T")} for reg in ("base", "core", "top")}


def _paper_results(fidelity="paper", dem="ok"):
    sc = {}
    for en, th in PAPER:
        sid = f"en{en}-th{th}"
        # EKT worse than the baselines on every paper scene: claim B1 "not reproduced"
        sc[sid] = {"scenario": {"id": sid, "en": en, "theta": th, "sidewalls": False},
                   "routes": {"bvp": {"status": "ok"}, "algebraic": {"status": "ok"}, "mu_i": {"status": "ok"}},
                   "errors": {"bvp": _regs(0.3), "mu_i": _regs(0.2)},
                   "dem": {"status": dem, "profile": {"z": [0.0]}}}
    return {"scenarios": sc, "existence": [], "fidelity": fidelity}


def _user_scene(res, sid="en0.8-th25", en=0.8, th=25.0):
    """A scene beyond the paper whose evidence contradicts the paper scenes' on B1 and claim 6."""
    out = copy.deepcopy(res)
    out["scenarios"][sid] = {"scenario": {"id": sid, "en": en, "theta": th, "sidewalls": False},
                             "routes": {"bvp": {"status": "ok"}, "mu_i": {"status": "ok"}},
                             "errors": {"bvp": _regs(0.01), "mu_i": _regs(0.5)},
                             "dem": {"status": "ordered", "profile": {"z": [0.0]}}}
    return out


def _verdicts(res):
    return {r["id"]: r["verdict"] for r in claims.claims_table(res)}


def test_the_paper_scenes_decide_b1_and_claim_6():
    v = _verdicts(_paper_results())
    assert v["B1"] == "not reproduced"  # EKT 0.3 vs baselines 0.2 on every paper scene
    assert v["6"] == "reproduced"  # every paper scene steady


def test_a_scene_beyond_the_paper_changes_no_verdict():
    res = _paper_results()
    before = _verdicts(res)
    with_user = _user_scene(res)
    # negative control: evaluated on the user's scene alone, B1 and claim 6 read the other way
    alone = {**with_user, "scenarios": {"en0.8-th25": with_user["scenarios"]["en0.8-th25"]}}
    assert claims.claim_ekt_beats_baselines(alone)["verdict"] == "reproduced"
    assert claims.claim_dem_range(alone)["verdict"] == "not reproduced"
    assert _verdicts(with_user) == before
    rows = {r["id"]: r for r in claims.claims_table(with_user)}
    # ... and the user's scene is shown, apart, with what it alone would say
    assert "en0.8-th25" in rows["B1"]["beyond"] and "reproduced" in rows["B1"]["beyond"]
    assert "en0.8-th25" not in rows["B1"]["evidence"]


def test_a_scene_variant_with_a_paper_cases_parameters_does_not_stand_in_for_it():
    res = _paper_results()
    before = _verdicts(res)
    res["variant_scenes"] = {"en0.7-th26-base180": {
        "scenario": {"id": "en0.7-th26-base180", "en": 0.7, "theta": 26.0, "sidewalls": False},
        "routes": {"bvp": {"status": "ok"}, "mu_i": {"status": "ok"}},
        "errors": {"bvp": _regs(0.01), "mu_i": _regs(0.5)}, "dem": {"status": "ordered", "profile": {"z": [0]}}}}
    assert _verdicts(res) == before
    assert "en0.7-th26-base180" in {r["id"]: r for r in claims.claims_table(res)}["6"]["beyond"]


@pytest.mark.parametrize("keep", [0, 3, 8])
def test_a_partial_sweep_gives_no_dem_verdict(keep):
    res = _paper_results()
    for sid in list(res["scenarios"])[keep:]:
        res["scenarios"][sid]["dem"] = {"status": "not_run", "profile": None}
    rows = {r["id"]: r for r in claims.claims_table(res)}
    for cid in claims.DEM_CLAIMS:
        assert rows[cid]["verdict"] == "not tested", cid
        assert f"{keep} of 9 paper scenes" in rows[cid]["why"]


def test_a_missing_paper_case_leaves_the_algebraic_claim_untested():
    res = _paper_results()
    assert _verdicts(res)["1b"] == "reproduced"
    del res["scenarios"]["en0.6-th26"]
    row = {r["id"]: r for r in claims.claims_table(res)}["1b"]
    assert row["verdict"] == "not tested" and "8 of 9" in row["why"]


def test_dem_claims_below_paper_level_are_not_verdicts_but_are_shown():
    res = _paper_results(fidelity="quick")
    rows = {r["id"]: r for r in claims.claims_table(res)}
    for cid in claims.DEM_CLAIMS:
        assert rows[cid]["verdict"] == "not tested"
        assert "paper level" in rows[cid]["why"]
    # what the quick-level DEM says is kept, labelled with its level
    assert "quick level would read: reproduced" in rows["6"]["beyond"]
    # the continuum claims do not depend on the DEM level
    assert rows["1b"]["verdict"] == "reproduced"


def test_every_row_has_the_beyond_column():
    rows = claims.claims_table({"scenarios": {}})
    assert all("beyond" in r for r in rows)


def test_the_constitutive_rows_are_judged_on_the_paper_scenes():
    """A law row reads the paper scenes' fitted factors; a user's scene with a perfect law does
    not make it hold."""
    res = _paper_results()
    summ = [{"law": "p", "region": "core", "ratio": 1.3, "ratio_se": 0.02, "n_points": 100}]
    for s in res["scenarios"].values():
        s["constitutive"] = {"status": "ok", "en": s["scenario"]["en"], "theta": s["scenario"]["theta"],
                             "summary_w1": summ}
    v = _verdicts(res)
    assert v["L21"] == "not reproduced"
    user = _user_scene(res)
    user["scenarios"]["en0.8-th25"]["constitutive"] = {"status": "ok", "en": 0.8, "theta": 25.0, "summary_w1": [
        {"law": "p", "region": "core", "ratio": 1.0, "ratio_se": 0.001, "n_points": 100}]}
    assert _verdicts(user)["L21"] == "not reproduced"
