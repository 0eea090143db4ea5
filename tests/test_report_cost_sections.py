"""The report's cost paragraphs: time to steady by start, scene by scene, and the harness overhead."""

import json

from validation import sections


def row(scene, t, start, set_="main", level="paper", engine="lammps"):
    return {"set": set_, "level": level, "engine": engine, "scenario": scene, "t_steady": t, "start": start}


def test_each_continuum_start_is_paired_with_its_scenes_main_entry():
    rows = [row("a", 300.0, "lammps b/paper at t = 9"), row("a", 100.0, "continuum bvp (full_pressure top)",
                                                               "from_continuum"),
            row("c", 270.0, "rest"), row("d", 250.0, "rest"), row("e", 90.0, "continuum bvp", "from_continuum"),
            row("a", 50.0, "continuum bvp", "from_continuum", engine="yade")]  # no yade main entry: unpaired
    got = sections._continuum_pairs(rows)
    assert [(g["scenario"], g["engine"]) for g in got] == [("a", "lammps")]
    g = got[0]
    assert (g["t_steady_continuum"], g["t_steady_main"], g["main_start"]) == (100.0, 300.0, "another run")
    assert g["speed_up"] == 3.0 and g["target_3x_met"] is True
    assert (g["t_steady_rest_median"], g["rest_runs"]) == (260.0, 2)


def test_the_overhead_section_reads_every_benchmark_run(tmp_path):
    p = tmp_path / "overhead.json"
    p.write_text(json.dumps({"runs": [
        {"written": "t1", "engine": "lammps", "fidelity": "paper", "scenario": "s", "segment_t": 10.0,
         "segments_per_attempt": 3, "pairs": [{}, {}], "median_overhead": 0.073,
         "median_between_segments_fraction": 0.036, "median_snapshot_overhead": 0.011, "target": 0.05}]}))
    title, body = sections.harness_overhead(tmp_path, p)
    assert "bare engine" in title and "0.073" in body
    csv = (tmp_path / "harness_overhead.csv").read_text().splitlines()
    assert len(csv) == 2 and csv[1].startswith("t1,lammps,paper")
    assert "overhead.json" in sections.harness_overhead(tmp_path, tmp_path / "none.json")[1]


def test_a_main_entry_continued_from_its_own_steady_end_state_is_timed_by_the_window_before_it(tmp_path):
    # the main entry is a fresh window (steady test passed after its minimum window, 110); the
    # scene's relaxation is the earlier window's 300 from a neighbour, and that is what both
    # the by-start table and the continuum pair use
    own = dict(row("a", 110.0, "lammps a/paper at t = 1500"), start_kind="own end state")
    rows = [own, row("a", 300.0, "lammps b/paper at t = 9", "earlier_window"),
            row("a", 100.0, "continuum bvp", "from_continuum"),
            dict(row("z", 120.0, "lammps z/paper at t = 800"), start_kind="own end state")]  # no window kept
    got = sections._continuum_pairs(rows)
    assert [(g["t_steady_main"], g["main_set"], g["main_start"]) for g in got] == [(300.0, "earlier_window",
                                                                                    "another run")]
    sections._time_to_steady(rows, [], tmp_path)
    lines = (tmp_path / "time_to_steady.csv").read_text().splitlines()
    other = [ln for ln in lines if ",another run," in ln]
    assert len(other) == 1 and ",1,300.0," in other[0] and "earlier_window" in other[0]
    assert not any("110" in ln or "120" in ln for ln in lines[1:])
