"""Exporting a finished DEM run into the committed data set (`export_run`): records, series, last
checkpoint, coarse-grained profiles, base plane, and the manifest last; written into a staging
folder and moved into place in one rename, so a killed export leaves the old entry or the new
one.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from continuum.fileio import atomic_write_text

from ..cache import write_manifest
from .files import (BASE_PLANE_FILE, EXPORTABLE, LAYERING_FILE, MAX_CHECKPOINT_BYTES, RELABEL_FILE,
                    RESULTS_DIR, SERIES_FILE, WIDTHS, entry_dir, read_profiles, write_profiles)
from .identity import cg_code, combined_cg_code, entry_key
from .runs import coarse_grain_run, layering_history, window, window_series
from .entry import load_entry


def _last_checkpoint(run_dir: Path) -> Path | None:
    try:
        st = json.loads((run_dir / "state.json").read_text())
    except (OSError, ValueError):
        st = {}
    if st.get("checkpoint"):
        p = run_dir / st["checkpoint"]
        if p.is_file():
            return p
    cks = sorted((run_dir / "checkpoints").glob("ckpt_*"))
    return cks[-1] if cks else None


def _with_start_cost(prov: dict[str, Any], dest: str | Path) -> dict[str, Any]:
    """The provenance with its start's cost (`harness.dem.cost.start_cost`) and its chain cost
    (`harness.dem.cost.chain_cost`) filled in from the committed entry it started from, for a run
    that adopted its start before the lifecycle recorded that cost: the entry of the start's level,
    engine and scenario whose end time is the start's t (exported before this run replaces it)."""
    from harness.dem import cost

    s = prov.get("start_from")
    if not s or s.get("chain_steps") is not None or None in (s.get("t"), s.get("fidelity"), s.get("scenario")):
        return prov
    def same_t(t) -> bool:
        return t is not None and math.isclose(float(t), float(s["t"]), rel_tol=1e-9, abs_tol=1e-6)

    e = load_entry(dest, s.get("fidelity"), s.get("engine", prov.get("engine", "yade")), s.get("scenario"))
    if e is None:
        return prov
    earlier = e.provenance.get("start_from") or {}
    if same_t(e.provenance.get("t_end")):
        s = dict(s, **cost.start_cost(e.provenance), cost_source="the committed entry it started from, at export")
    elif (same_t(earlier.get("t")) and earlier.get("chain_steps") is not None
          and e.provenance.get("t_end") == prov.get("t_end")):
        s = earlier  # this run exported again: its earlier export recorded the start's cost
    else:
        return prov
    out = dict(prov, start_from=s)
    out["chain_steps"], out["chain_wall_s"] = cost.chain_cost(prov.get("steps"), prov.get("wall_s"), s,
                                                              prov.get("scenario"), (prov.get("fidelity") or {}).get("name"),
                                                              prov.get("engine", "yade"))
    return out


def base_plane(prov: dict[str, Any], state: dict[str, Any], source: str,
               profiles: dict[str, pd.DataFrame] | None = None) -> dict[str, Any]:
    """The base plane of one run (`harness.dem.base_plane`): ``state`` holds ``pos`` and
    ``fixed`` of one state in the snapshot frame (a snapshot or an exported checkpoint), named by
    ``source``; the time mean of the trapped spheres from the w = 0.1 d profile where given."""
    from harness.dem import base_plane as bp

    eff = prov.get("effective_scenario") or {}
    box = (float(eff["lx"]), float(eff["ly"]))
    out = bp.effective_base(state["pos"], state["fixed"], box, (True, not eff.get("sidewalls", False)))
    out["source"] = source
    if profiles and "w01" in profiles:
        out.update(bp.trapped_from_profile(profiles["w01"], box[0] * box[1]))
    return out


def write_base_plane(entry: str | Path, log: Callable[[str], None] = print) -> dict[str, Any] | None:
    """Measure a committed entry's base plane from its checkpoint (read by its engine:
    `export_state`) and write `BASE_PLANE_FILE` beside it; None when the entry has no checkpoint
    or its engine cannot read it here."""
    from harness.dem.executor import make_engine

    entry = Path(entry)
    prov = json.loads((entry / "provenance.json").read_text())
    ck = next(iter(sorted(entry.glob("checkpoint*"))), None)
    if ck is None:
        return None
    eng = make_engine(prov.get("engine", "yade"))
    with tempfile.TemporaryDirectory(prefix="ekt-base-plane-") as tmp:
        try:
            clock = eng.export_state(ck, Path(tmp) / "state.npz", Path(tmp))
        except (NotImplementedError, FileNotFoundError, RuntimeError, OSError) as exc:
            log(f"base plane of {entry}: {exc}")
            return None
        with np.load(Path(tmp) / "state.npz") as z:
            state = {"pos": z["pos"], "fixed": z["fixed"]}
    out = base_plane(prov, state, f"{ck.name} at t = {clock['t']:.2f} (d/g)^1/2", read_profiles(entry))
    atomic_write_text(entry / BASE_PLANE_FILE, json.dumps(out, indent=1) + "\n")
    return out


def filed_id(prov: dict[str, Any]) -> tuple[str, dict[str, Any] | None]:
    """The scene id a finished run is filed under, and a relabel record when that is not the id
    its provenance names: the named scene if the run simulated it (`Scenario.dem_mismatch` at the
    run's level), else the one known scene (scene directories and variants) it did simulate. A
    run of a scene that has since changed (e.g. the matrix moved to another base) is thus filed
    under the scene it ran, never under a name that now means another scene."""
    from harness import scenarios as scn
    from harness.dem import fidelity as fid

    sid, ran = prov.get("scenario"), prov.get("effective_scenario")
    try:
        level = fid.get((prov.get("fidelity") or {}).get("name"))
    except (KeyError, ValueError, TypeError):
        return sid, None
    if not ran:
        return sid, None
    known = {s.id: s for s in scn.load_all(errors=[])}
    for v in scn.variants():
        known.setdefault(v.id, v)

    def runs(s) -> bool:
        return not level.apply(s).dem_mismatch(ran)

    if sid in known and runs(known[sid]):
        return sid, None
    hits = [i for i, s in known.items() if runs(s)]
    if len(hits) != 1:
        return sid, None
    why = (f"{sid} ran the scene now named {hits[0]}" if sid not in known else
           f"{sid} now names another scene ({'; '.join(level.apply(known[sid]).dem_mismatch(ran))}); "
           f"the run simulated {hits[0]}") + f": filed under {hits[0]}"
    return hits[0], {"scenario_in_provenance": sid, "filed_as": hits[0], "why": why}


def export_run(run_dir: str | Path, dest: str | Path = RESULTS_DIR, log: Callable[[str], None] = print,
               stride: int = 1) -> Path:
    """Export the finished run in ``run_dir`` to ``dest/dem_<fidelity>/<engine>/<scenario>/``.

    ``stride``: coarse-grain every stride-th snapshot of the averaging window (recorded in the
    manifest as ``snapshot_stride``; the standard errors are those of the subsample).
    Raises ValueError naming the file when the run is not finished (no provenance/status) or
    has no snapshots to coarse-grain.
    """
    if not (isinstance(stride, int) and stride >= 1):
        raise ValueError(f"stride must be an integer >= 1; got {stride!r}")
    run_dir = Path(run_dir)
    try:
        prov = json.loads((run_dir / "provenance.json").read_text())
        status = json.loads((run_dir / "status.json").read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"RUN_DIR {run_dir}: not a finished DEM run (provenance.json/status.json: {exc})") from None
    if status.get("status") not in EXPORTABLE:
        raise ValueError(f"RUN_DIR {run_dir}: status {status.get('status')!r}; only {' or '.join(EXPORTABLE)} runs "
                         "are exported")
    eff = prov.get("effective_scenario") or {}
    sid, engine = prov.get("scenario") or status.get("scenario"), prov.get("engine", "yade")
    fid = (prov.get("fidelity") or {}).get("name") or status.get("fidelity")
    if not (sid and fid):
        raise ValueError(f"RUN_DIR {run_dir}: provenance.json names no scenario or fidelity")
    sid, relabel = filed_id(prov)
    final = entry_dir(dest, fid, engine, sid)
    final.parent.mkdir(parents=True, exist_ok=True)
    # staging folders of this entry left by an export that was killed (one export of an entry at a time)
    for stale in final.parent.glob(f".{sid}.export.*"):
        shutil.rmtree(stale, ignore_errors=True)
    stage = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{sid}.export."))
    try:
        names, profiles = [], {}
        cg = cg_code()
        if status.get("status") == "ordered":
            log(f"dem-export {engine}/{sid}/{fid}: crystallized (ordered): records and series only, no profiles")
        elif any(parts_snaps := window(run_dir)):
            parts, snaps = parts_snaps
            kept = f" and {len(parts)} partial average(s) of {sum(c.n for c in parts)}" if parts else ""
            side = bool(eff.get("sidewalls", False))
            log(f"dem-export {engine}/{sid}/{fid}: coarse-graining {len(snaps[::stride])} snapshots"
                + (f" (every {stride}th of {len(snaps)})" if stride > 1 else "") + f"{kept} at w = 1, 1 (eq. 17), "
                + ("0.1 (spanwise averaged)" if side else "0.5, 0.25, 0.1"))
            profiles = coarse_grain_run(run_dir, side, float(eff.get("lz", 60.0)), stride)
            cg = combined_cg_code(parts, bool(snaps))
            names = write_profiles(stage, profiles)
        elif status.get("status") != "ordered":
            raise ValueError(f"RUN_DIR {run_dir}: no snapshots to coarse-grain")
        series = window_series(run_dir) if profiles else None
        if series is not None:
            np.savez_compressed(stage / SERIES_FILE, **series)
            names.append(SERIES_FILE)
        lay = layering_history(run_dir, engine)
        if len(lay):
            atomic_write_text(stage / LAYERING_FILE, lay.to_csv(index=False, float_format="%.6g"))
            names.append(LAYERING_FILE)
        atomic_write_text(stage / "provenance.json", json.dumps(_with_start_cost(prov, dest), indent=2) + "\n")
        names.append("provenance.json")
        for f in ("status.json", "energy.csv"):
            if (run_dir / f).exists():
                shutil.copyfile(run_dir / f, stage / f)
                names.append(f)
        last = sorted((run_dir / "snapshots").glob("snap_*.npz"))
        if last and eff.get("lx"):
            from harness.snapshot import load_snapshot

            s = load_snapshot(last[-1])
            plane = base_plane(prov, {"pos": s.pos, "fixed": s.fixed}, f"{last[-1].name} at t = {s.time:.2f} "
                               "(d/g)^1/2", profiles)
            atomic_write_text(stage / BASE_PLANE_FILE, json.dumps(plane, indent=1) + "\n")
            names.append(BASE_PLANE_FILE)
        if relabel is not None:
            atomic_write_text(stage / RELABEL_FILE, json.dumps(relabel, indent=1) + "\n")
            names.append(RELABEL_FILE)
            log(f"dem-export: {relabel['why']}")
        verdicts = {k: prov.get(k, status.get(k)) for k in ("status", "message", "failure", "steady_state", "core",
                                                             "t_steady", "t_averaged", "layering", "t_ordered")}
        atomic_write_text(stage / "verdicts.json", json.dumps(verdicts, indent=2, default=str) + "\n")
        names.append("verdicts.json")
        ck = _last_checkpoint(run_dir)
        checkpoint = None
        if ck is not None and ck.stat().st_size <= MAX_CHECKPOINT_BYTES:
            suffix = "".join(ck.suffixes)
            checkpoint = f"checkpoint{suffix}"
            shutil.copyfile(ck, stage / checkpoint)
            names.append(checkpoint)
        elif ck is not None:
            log(f"dem-export: checkpoint {ck.name} ({ck.stat().st_size} bytes) exceeds {MAX_CHECKPOINT_BYTES}: not kept")
        payload = {"scenario": sid, "engine": engine, "fidelity": fid, "status": status.get("status"),
                   "run_dir": str(run_dir), "cg_code": cg, "checkpoint": checkpoint,
                   "n_snapshots": int(profiles["w1"].attrs["n_snapshots"]) if profiles else 0,
                   "widths": {k: v[:2] for k, v in WIDTHS.items() if k in profiles or not profiles},
                   "snapshot_stride": stride}
        write_manifest(stage, entry_key(prov, cg), payload, names)
        os.chmod(stage, 0o755)
        old = None
        if final.exists():
            old = final.with_name(f".{sid}.old.{os.getpid()}")
            final.rename(old)
        stage.rename(final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    log(f"dem-export: wrote {final}")
    return final
