"""The kind of a run's start, as the cost prediction and the report's time-to-steady tables use it."""

import json

from harness.dem import cost
from harness.dem.starts import start_kind


def test_a_start_from_the_same_scene_and_level_is_its_own_end_state_only_on_the_same_engine():
    src = {"scenario": "s", "fidelity": "paper", "t": 10.0, "engine": "lammps"}
    assert start_kind(src, "s", "paper", "lammps") == "own end state"
    assert start_kind(src, "s", "paper", "yade") == "another run"  # the other engine's end state
    assert start_kind(src, "s", "standard", "lammps") == "another run"  # another level
    assert start_kind(src, "t", "paper", "lammps") == "another run"
    assert start_kind(None, "s", "paper") == "rest"


def test_the_predicted_time_to_steady_leaves_out_fresh_windows_of_steady_flows(tmp_path):
    def prov(name, sid, t, start):
        d = tmp_path / "dem_paper" / "lammps" / name
        d.mkdir(parents=True)
        (d / "provenance.json").write_text(json.dumps({"scenario": sid, "fidelity": {"name": "paper"},
                                                       "engine": "lammps", "t_steady": t, "start_from": start}))
    prov("a", "a", 300.0, {"scenario": "b", "fidelity": "paper", "t": 9.0})
    prov("c", "c", 110.0, {"scenario": "c", "fidelity": "paper", "t": 900.0})
    assert cost.committed_t_steady("paper", True, tmp_path) == [300.0]
