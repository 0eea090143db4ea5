"""Claim 1a with the DEM-calibrated laws, judged from a theta_max table written by hand."""

from validation import claims

HEAD = "top,en,laws,theta_start,theta_max,limit,bracket_lo,bracket_hi,message\n"


def rows(tmp_path, text):
    (tmp_path / claims.CALIBRATED_EXISTENCE).write_text(HEAD + text)
    return {r["id"]: r for r in claims.claim_existence_calibrated({"scenarios": {"x": {}}}, tmp_path)}


def test_a_branch_that_ends_between_24_and_26_at_en_07_reproduces_the_claim(tmp_path):
    got = rows(tmp_path, "full_pressure,0.5,calibrated,22,30.5,fold,30.5,30.5625,m\n"
                         "full_pressure,0.7,calibrated,22,25.0,fold,25.0,25.0625,m\n")
    assert got["1a[calibrated, full_pressure]"]["verdict"] == "reproduced"


def test_a_steady_state_at_en_07_26_deg_contradicts_the_claim(tmp_path):
    r = rows(tmp_path, "full_pressure,0.5,calibrated,22,30.5,fold,30.5,30.5625,m\n"
                       "full_pressure,0.7,calibrated,22,27.0,fold,27.0,27.0625,m\n")["1a[calibrated, full_pressure]"]
    assert r["verdict"] == "not reproduced" and "e_n=0.7, 26°" in r["why"] and "28°" not in r["why"].split(";")[0]


def test_angles_below_the_continuation_start_are_not_tested_unless_a_decided_case_fails(tmp_path):
    got = rows(tmp_path, "printed,0.5,calibrated,31,38,fold,38,38.0625,m\n"
                         "printed,0.7,calibrated,31,37,fold,37,37.0625,m\n")
    assert got["1a[calibrated, printed]"]["verdict"] == "not tested"
    # a scan with no solution over [10, 34] decides e_n = 0.5 at every paper angle: against the claim
    got = rows(tmp_path, "printed,0.5,calibrated,34,,no_solution,,10,m\nprinted,0.7,calibrated,31,37,fold,37,37.06,m\n")
    r = got["1a[calibrated, printed]"]
    assert r["verdict"] == "not reproduced" and "e_n=0.5, 24°" in r["why"] and "not tested: e_n=0.7" in r["why"]


def test_without_the_table_the_row_says_what_to_run(tmp_path):
    r = claims.claim_existence_calibrated({"scenarios": {"x": {}}}, tmp_path)[0]
    assert r["verdict"] == "not tested" and "calibrated_existence" in r["why"]


def test_the_calibrated_table_used_the_factors_the_data_set_gives():
    """The committed theta_max table's calibrated rows carry the k factors that
    `law_factors_from_dataset` computes from the committed entries today (the value handed from the
    DEM analyses to the continuum variant is the one the data set implies, not a report's copy)."""
    import csv

    import pytest

    from harness import layout
    from validation.stage_calibrated import law_factors_from_dataset

    by_en = law_factors_from_dataset()["by_en"]
    table = list(csv.DictReader((layout.RESULTS_DIR / claims.CALIBRATED_EXISTENCE).open()))
    rows = [r for r in table if r["laws"] == "calibrated"]
    assert rows
    for r in rows:
        f = by_en[f"{float(r['en']):g}"]
        for k in ("k_p", "k_s", "k_gamma", "k_q"):
            assert float(r[k]) == pytest.approx(f[k], rel=1e-9), (r["top"], r["en"], k)
    for r in (r for r in table if r["laws"].startswith("calibrated_")):  # one law at a time
        only, f = r["laws"][len("calibrated_"):], by_en[f"{float(r['en']):g}"]
        for k in ("k_p", "k_s", "k_gamma", "k_q"):
            assert float(r[k]) == pytest.approx(f[k] if k == only else 1.0, rel=1e-9), (r["laws"], r["en"], k)


def test_rows_saved_by_separate_sweeps_are_merged_not_overwritten(tmp_path, monkeypatch):
    from validation import calibrated_existence as ce

    monkeypatch.setattr(ce, "CSV", tmp_path / "t.csv")
    monkeypatch.setattr(ce, "JSON", tmp_path / "t.json")
    row = {c: "" for c in ce.COLUMNS}
    ce._save(("full_pressure", 0.5, "calibrated"), dict(row, top="full_pressure", en=0.5, laws="calibrated",
                                                         theta_max=33.0), {"s": 1})
    # another process's sweep wrote its row in between: this one must keep it
    ce._save(("printed", 0.7, "calibrated"), dict(row, top="printed", en=0.7, laws="calibrated", theta_max=30.0),
             {"s": 1})
    got = {(r["top"], r["laws"]): r["theta_max"] for r in ce._load().values()}
    assert got == {("full_pressure", "calibrated"): "33.0", ("printed", "calibrated"): "30.0"}
