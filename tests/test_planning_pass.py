"""The parallel sweep's planning pass: missing solves travel in the pass's results, not in a side channel."""

from validation import pipeline
from validation.config import ValidateConfig
from validation.stage_continuum import SolveSpec, planned_specs


def test_planned_specs_are_found_anywhere_in_the_results_once_each():
    a = SolveSpec("s", "bvp", "bvp", {"en": 0.7}, {})
    b = SolveSpec("s", "fipy", "fipy", {"en": 0.7}, {})
    res = {"scenarios": {"s": {"routes": {"bvp": {"status": "planned", "spec": a},
                                          "ok": {"status": "ok", "spec": "not a spec"}}}},
           "cost": [{"status": "planned", "spec": b}, {"status": "planned", "spec": a}]}
    assert sorted(s.stage for s in planned_specs(res)) == ["bvp", "fipy"]
    assert planned_specs({"x": [{"status": "ok"}]}) == []


def test_a_two_job_sweep_plans_its_solves_and_gives_what_one_job_gives(tmp_path):
    # a scene without DEM data at this level: its two continuum routes are the sweep's only solves
    def sweep(jobs, name):
        cfg = ValidateConfig(fidelity="smoke", routes=("algebraic", "bvp"), jobs=jobs, existence=False, cost=False,
                             cache_root=tmp_path / name, dem_root=tmp_path / "runs", out=tmp_path / f"rep_{name}",
                             log=lambda m: None)
        return pipeline.run_validate(["en0.7-th26"], cfg)

    one, two = sweep(1, "one"), sweep(2, "two")
    r1, r2 = one["scenarios"]["en0.7-th26"]["routes"], two["scenarios"]["en0.7-th26"]["routes"]
    assert set(r1) == set(r2) == {"algebraic", "bvp"}
    for k in r1:
        assert r2[k]["status"] == r1[k]["status"] != "planned"
        assert "spec" not in r2[k] and r2[k]["cached"] is True  # solved in the parallel step, read back
        assert r2[k].get("h") == r1[k].get("h")
