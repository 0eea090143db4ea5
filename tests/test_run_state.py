"""The persistent run state (`harness.dem.run.state.RunState`) against the state.json format.

The format is a contract: a run started by an earlier version of the harness resumes with this
one, and a state read and written again is the same file. The committed resume bundle
(`validation/results/resume_bundle/`, read here, never written) holds states written by the code
before `RunState` existed. Keys a state does not know are kept (in place), not refused: the
earlier code carried every key through a resume, so keeping them is what it did, and a state
written by a newer harness keeps its keys when resumed by this one. A file lacking one of the
keys every state has is refused (ValueError), as a file that is not JSON is."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from harness.dem.run import STATE_VERSION, RunState
from harness.dem.run import rundir
from harness.dem.run.state import ALWAYS, OPTIONAL

ROOT = Path(__file__).resolve().parents[1]
BUNDLE = sorted((ROOT / "validation" / "results" / "resume_bundle").glob("*/*/*/state.json"))


def _dump(d: dict) -> str:
    """How state.json is written (`continuum.fileio.atomic_write_json`)."""
    return json.dumps(d, indent=2) + "\n"


def test_the_bundle_has_states_to_check():
    # the resume bundle's runs change from session to session; some LAMMPS state is always kept
    # (a running run's, or an older run's record)
    assert any("/lammps/" in str(p) for p in BUNDLE), BUNDLE


@pytest.mark.parametrize("path", BUNDLE, ids=lambda p: str(p.relative_to(p.parents[3])))
def test_a_committed_state_round_trips_unchanged(path, tmp_path):
    text = path.read_text()
    st = RunState.read(path)
    assert _dump(st.to_dict()) == text  # the same JSON, key order included
    assert list(st) == list(json.loads(text)) and st == json.loads(text)
    st.write(tmp_path / "state.json")
    assert (tmp_path / "state.json").read_bytes() == path.read_bytes()
    # the typed fields read what the file says
    d = json.loads(text)
    assert (st.t, st.phase, st.segment, st.checkpoint) == (d["t"], d["phase"], d["segment"], d["checkpoint"])
    assert st.order == d.get("order") and st.core == d.get("core")


def test_a_bundled_run_resumes_from_its_verified_checkpoint(tmp_path):
    """The persistence of a bundled run (written by the earlier code) under this code: its
    checkpoint passes the sha256 check, no fall-back, and the state saved again differs from the
    committed one in the resume count only."""
    src = next(p.parent for p in BUNDLE if "/lammps/" in str(p))
    run = tmp_path / "run"
    shutil.copytree(src, run)
    before = json.loads((run / "state.json").read_text())
    notes: list[str] = []
    st, resumed = rundir.load(run, before["fingerprint"], True, notes)
    assert resumed and notes == [], notes
    rundir.save(run, st)
    after = json.loads((run / "state.json").read_text())
    assert list(after) == list(before) and after == dict(before, resumes=before["resumes"] + 1)


def test_unknown_keys_are_kept_in_place_and_the_code_cannot_invent_one():
    d = json.loads(BUNDLE[0].read_text())
    items = list(d.items())
    items.insert(7, ("key_of_a_newer_harness", {"x": [1, 2]}))
    items.append(("another_one", None))
    d2 = dict(items)
    st = RunState.from_dict(d2)
    assert _dump(st.to_dict()) == _dump(d2)
    assert st["key_of_a_newer_harness"] == {"x": [1, 2]} and "another_one" in st
    st["key_of_a_newer_harness"] = 3  # a kept key may be rewritten (it stays in place)
    assert list(st) == list(d2) and st.to_dict()["key_of_a_newer_harness"] == 3
    with pytest.raises(KeyError, match="no field 'tilt'"):
        st["tilt"] = 1.0
    with pytest.raises(AttributeError, match="no field 'tilt'"):
        st.tilt = 1.0
    assert "tilt" not in st


def test_a_file_without_the_keys_every_state_has_is_refused(tmp_path):
    d = json.loads(BUNDLE[0].read_text())
    del d["snapshot_index"]
    with pytest.raises(ValueError, match="no snapshot_index"):
        RunState.from_dict(d)
    with pytest.raises(ValueError, match="JSON object"):
        RunState.from_dict([1, 2])
    # on resume it counts as unreadable: the run starts again and says why
    run = tmp_path / "run"
    run.mkdir()
    (run / "state.json").write_text(json.dumps(d))
    notes: list[str] = []
    st, resumed = rundir.load(run, d["fingerprint"], True, notes)
    assert not resumed and st.phase == "settle" and notes == ["state.json unreadable: restarted from scratch"]
    assert not (run / "state.json").exists()


def test_a_fresh_state_is_the_one_the_earlier_code_wrote():
    expect = {"version": STATE_VERSION, "fingerprint": "f", "phase": "settle", "segment": 0, "checkpoint": None,
              "checkpoint_sha256": None, "t": 0.0, "iter": 0, "t_tilt": None, "t_steady": None, "t_avg0": None,
              "snapshot_index": 0, "segments": [], "steps": 0, "wall_s": 0.0, "verdict": None, "history": [],
              "reset_contacts": False, "start_from": None, "resumes": 0, "recovered": []}
    st = RunState.fresh("f")
    assert _dump(st.to_dict()) == _dump(expect) and tuple(expect) == ALWAYS
    assert len(ALWAYS) + len(OPTIONAL) == len(set(ALWAYS) | set(OPTIONAL))


def test_optional_keys_appear_in_the_order_they_are_first_recorded():
    st = RunState.fresh("f")
    assert st.order is None and "order" not in st and st.get("order", []) == []
    st.setdefault("order", []).append({"t": 1.0})
    st.update(phase="average", t_avg0=3.0, avg_i0=0, core={})
    st.base_gap = None  # recorded as null: present, unlike an optional key never recorded
    assert list(st)[len(ALWAYS):] == ["order", "avg_i0", "core", "base_gap"]
    assert st.to_dict()["base_gap"] is None and "base_gap" in st
    st.final_status = "ok"
    assert st.pop("final_status") == "ok" and "final_status" not in st and st.final_status is None
    assert st.pop("final_message", None) is None
    with pytest.raises(KeyError, match="every state"):
        del st["t"]
    c = st.copy()
    c.t = 5.0
    assert st.t == 0.0 and list(c) == list(st)
    assert RunState.from_dict(json.loads(_dump(st.to_dict()))) == st
