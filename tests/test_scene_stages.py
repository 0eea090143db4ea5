"""The stages of one scene read as a list: each reads only what an earlier stage wrote."""

from types import SimpleNamespace

from validation import scene_stages as ss


def test_every_stage_reads_only_keys_written_by_an_earlier_stage():
    written = {"scenario"}
    for st in ss.SCENE_STAGES:
        assert set(st.needs) <= written, (st.key, set(st.needs) - written)
        assert st.key not in written, f"{st.key} written twice"
        written.add(st.key)
    # the DEM's boundary values reach the continuum through their own stage, not inside another
    keys = [st.key for st in ss.SCENE_STAGES]
    assert keys.index("top_layer") < keys.index("dem_boundaries") < keys.index("dem_bc_routes")
    assert dict((st.key, st.needs) for st in ss.SCENE_STAGES)["dem_bc_routes"] == ("model", "dem_boundaries")


def test_a_skipped_stage_writes_nothing_and_a_guarded_failure_is_a_record(monkeypatch):
    logs = []
    inputs = ss.SceneInputs(cache=None, sc=SimpleNamespace(id="s", en=0.7, theta=26.0, sidewalls=False),
                            cfg=SimpleNamespace(log=logs.append), runs={}, compute=False)

    def boom(i, a):
        raise RuntimeError("planted")

    stages = (ss.Stage("a", lambda i: 1), ss.Stage("b", lambda i, a: ss.SKIP, ("a",)),
              ss.Stage("c", boom, ("a",), guarded=True), ss.Stage("d", lambda i, b: b is None, ("b",)))
    entry = ss.run_scene(inputs, stages)
    assert entry["a"] == 1 and "b" not in entry and entry["d"] is True
    assert entry["c"]["status"] == "failed" and "planted" in entry["c"]["message"]
    assert any("planted" in m for m in logs)
