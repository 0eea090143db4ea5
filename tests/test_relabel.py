"""Every committed DEM entry is filed under the scene it simulated.

The nine no-sidewall matrix scenes moved to the paper's 0.4 d base (130 glued spheres); their
earlier runs on 180 spheres are the ``-base180`` variant family. These tests read the committed
data set (real engine output) and check that no entry stands under a name that now means
another scene, and that the moves are recorded where a reader looks (``relabel.json``).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from harness import scenarios as scn
from validation import dataset

ROOT = Path(__file__).resolve().parents[1] / "validation" / "results"


def _entries():
    sets = [ROOT] + sorted(p for p in (ROOT / dataset.VARIANTS_DIR).glob("*") if p.is_dir())
    for root in sets:
        for fid, eng, sid in dataset.list_entries(root):
            yield root, fid, eng, sid


def test_every_committed_entry_is_filed_under_the_scene_it_ran():
    bad, n = [], 0
    for root, fid, eng, sid in _entries():
        e = dataset.load_entry(root, fid, eng, sid)
        if e is None or not e.provenance.get("effective_scenario"):
            continue
        n += 1
        filed, _ = dataset.filed_id(e.provenance)
        if filed != sid:
            bad.append(f"{e.path}: ran {filed}")
    assert n >= 40 and not bad, bad  # 40: the committed set has ~50 entries with an effective scenario


def test_an_entry_under_another_id_says_so_beside_its_provenance():
    moved = 0
    for root, fid, eng, sid in _entries():
        e = dataset.load_entry(root, fid, eng, sid)
        if e is None or e.provenance.get("scenario") in (None, sid):
            continue
        rec = json.loads((e.path / dataset.RELABEL_FILE).read_text())
        assert rec["filed_as"] == sid and rec["scenario_in_provenance"] == e.provenance["scenario"]
        moved += 1
    assert moved >= 25  # 18 paper, 8 lower-level and window entries of the 180-sphere base, 8 of the 130


def test_the_paper_scenes_run_on_the_paper_base():
    """The matrix's base has the paper's mean edge gap 0.4 d (Sec. 2.1), measured: 0.39 d; the
    tolerance 0.05 d is a tenth of a gap, far below the 180-sphere base's 0.16 d."""
    flat = [s for s in scn.paper_scenes().values() if not s.sidewalls]
    assert len(flat) == 9
    for s in flat:
        assert s.base_gap("measured") == pytest.approx(0.4, abs=0.05)
        e, why = dataset.entry_of(ROOT, "paper", "lammps", s)
        assert why is None and (e is None or e.provenance["effective_scenario"]["n_base"] == s.n_base)


def test_an_entry_of_another_base_is_refused_with_the_field_named(tmp_path):
    src = dataset.entry_dir(ROOT, "paper", "lammps", "en0.7-th26-base180")
    dst = dataset.entry_dir(tmp_path, "paper", "lammps", "en0.7-th26")
    shutil.copytree(src, dst)
    e, why = dataset.entry_of(tmp_path, "paper", "lammps", scn.get("en0.7-th26"))
    assert e is None and "n_base: 180 vs 130" in why and "not used" in why
    e, why = dataset.entry_of(tmp_path, "paper", "lammps", scn.get("en0.7-th26-base180"))
    assert e is None and why is None  # nothing filed under that id in tmp_path


def test_a_run_of_a_renamed_scene_is_filed_under_the_scene_it_simulated():
    sc = scn.get("en0.6-th28-base180")
    ran = {**sc.to_dict(), "id": "en0.6-th28"}  # a run of the matrix scene before the base moved
    sid, rec = dataset.filed_id({"scenario": "en0.6-th28", "effective_scenario": ran,
                                     "fidelity": {"name": "paper"}})
    assert sid == "en0.6-th28-base180" and "n_base: 180 vs 130" in rec["why"]
    gone = {**scn.get("en0.6-th28").to_dict(), "id": "en0.6-th28-base130"}  # a variant file since removed
    sid, rec = dataset.filed_id({"scenario": "en0.6-th28-base130", "effective_scenario": gone,
                                     "fidelity": {"name": "paper"}})
    assert sid == "en0.6-th28" and rec["scenario_in_provenance"] == "en0.6-th28-base130"
    sid, rec = dataset.filed_id({"scenario": "en0.6-th28", "effective_scenario": {**ran, "n_base": 150},
                                     "fidelity": {"name": "paper"}})
    assert (sid, rec) == ("en0.6-th28", None)  # no known scene matches: kept under its own name
