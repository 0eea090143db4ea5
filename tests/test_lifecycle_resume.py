"""The run lifecycle on resume (`harness.dem.run`), without an engine."""


def test_a_resumed_average_without_its_snapshots_starts_its_window_again(tmp_path):
    """A resume bundle keeps checkpoints, not snapshots: resumed in the averaging phase with
    snapshots missing, the window restarts at the resume time (averages and the time averaged
    then describe the same snapshots); with every snapshot there, nothing changes."""
    from types import SimpleNamespace

    from harness.dem.run.phases import Run as _Run

    snap = tmp_path / "snapshots"
    snap.mkdir()
    run = SimpleNamespace(dir=tmp_path, snapdir=snap, notes=[])
    for i in range(3):
        (snap / f"snap_{i:06d}.npz").write_bytes(b"x")
    st = {"phase": "average", "snapshot_index": 3, "t": 500.0, "t_avg0": 400.0}
    _Run.restart_average_if_snapshots_lost(run, st)
    assert st["t_avg0"] == 400.0 and run.notes == [] and len(list(snap.iterdir())) == 3
    (snap / "snap_000001.npz").unlink()  # one of the window's snapshots is gone
    _Run.restart_average_if_snapshots_lost(run, st)
    assert st["t_avg0"] == 500.0 and list(snap.iterdir()) == []
    assert st["avg_restarts"] == [{"t": 500.0, "snapshots_lost": 1, "t_avg0_was": 400.0}]
    assert "averaging restarted at t = 500.0" in run.notes[0]
    flow = {"phase": "flow", "snapshot_index": 0, "t": 10.0, "t_avg0": None}
    _Run.restart_average_if_snapshots_lost(run, flow)
    assert flow["t_avg0"] is None
