"""The committed DEM data set: what is worth keeping of a finished DEM run, and reading it back.

Units d = ρ_p = g = 1. A DEM run (``<root>/<engine>/<scenario>/<fidelity>/``, see `harness.dem`)
is exported to ``validation/results/dem_<fidelity>/<engine>/<scenario>/`` as:

- ``provenance.json``, ``status.json`` — copies of the run's own records;
- ``verdicts.json`` — the run's status, message, steady-state test and core statistics;
- ``energy.csv`` — the run's series t, KE, h, u_mean, steps;
- the run's last checkpoint (``checkpoint<suffix>``, a few hundred kB to ~2 MB), from which the
  run can be continued;
- ``profiles_w1.csv`` (w = 1 d with the eq. 17 correction), ``profiles_w1_raw.csv`` (w = 1 d,
  uncorrected) and ``profiles_w01.csv`` (w = 0.1 d), time-averaged over the run's snapshots with
  block-averaging standard errors (``*_se``), every column `harness.coarse_grain` outputs —
  never the snapshot series itself;
- ``manifest.json`` last: the SHA-256 of every file and the entry's key (the run's identity and
  the coarse-graining code), in the format of `validation.cache`.

An entry is written into a staging folder and moved into place in one rename, so a killed
export leaves either the old entry or the new one. `load_entry` returns an entry only if its
manifest verifies. The older ``dem_quick/<scenario>/`` layout (provenance, status and energy of
three YADE runs, no profiles) stays readable: `load_entry` returns it without profiles.
"""

from __future__ import annotations

import functools
import json
import math
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from harness import layout

import numpy as np
import pandas as pd

from continuum.fileio import atomic_write_text

from . import compare
from .cache import module_code_hash, read_manifest, sha256_bytes, stage_key, write_manifest

RESULTS_DIR = layout.RESULTS_DIR
#: The coarse-grained widths of an entry: name → (w in d, eq. 17 correction, file name).
#: w = 0.5 and 0.25 d (uncorrected, on the w = 0.1 grid) complete the ladder of widths the
#: boundary values are extrapolated on (w -> 0 at z_b); entries exported before them hold three.
WIDTHS = {"w1": (1.0, True, "profiles_w1.csv"), "w1_raw": (1.0, False, "profiles_w1_raw.csv"),
          "w01": (0.1, False, "profiles_w01.csv"), "w05": (0.5, False, "profiles_w05.csv"),
          "w025": (0.25, False, "profiles_w025.csv")}
#: The widths every entry has (the rest may be missing from an older entry or partial average).
CORE_WIDTHS = ("w1", "w1_raw", "w01")


def _combine_widths(frames: list[dict[str, pd.DataFrame]]) -> dict[str, pd.DataFrame]:
    """Each width's frames combined (`harness.cg.combine.combine_frames`), for the widths every
    part holds (a window whose first part predates a width has none of it)."""
    from harness.cg.combine import combine_frames

    return {k: combine_frames([f[k] for f in frames]) for k in WIDTHS if all(k in f for f in frames)}
#: Provenance fields that identify a DEM run (not ``code_version``: it changes with every commit).
RUN_IDENTITY = ("effective_scenario_sha256", "script_sha256", "contact", "engine", "engine_version", "seeds",
                "steps", "t_end", "status")
#: The entry point of the coarse-graining this module runs (its code is part of the key).
CG_MODULE = "harness.coarse_grain"
#: Run statuses an entry is made of: steady or not, the profiles are evidence; an ``ordered`` run
#: (crystallized, stopped before averaging) keeps its records, series and end state, no profiles.
EXPORTABLE = ("ok", "not_steady", "ordered")
#: Checkpoints larger than this are not committed (the data set is meant to stay small).
MAX_CHECKPOINT_BYTES = 4_000_000


def run_identity(prov: dict[str, Any]) -> dict[str, Any]:
    """What identifies a finished run, from its provenance."""
    return {k: prov.get(k) for k in RUN_IDENTITY}


def cg_code() -> str:
    """Hash of the coarse-graining code (see `validation.cache.module_code_hash`)."""
    return module_code_hash(CG_MODULE)


def entry_key(prov: dict[str, Any], cg: str | None = None) -> str:
    """Key of the DEM stage for the run behind ``prov``: its identity and the CG code."""
    return stage_key(run=run_identity(prov), cg_code=cg or cg_code())


def entry_dir(results_root: str | Path, fidelity: str, engine: str, scenario: str) -> Path:
    return layout.entry_dir(results_root, fidelity, engine, scenario)


def snapshots(run_dir: str | Path) -> list[Path]:
    return sorted((Path(run_dir) / "snapshots").glob("*.npz"))


#: Entry file of the run's layering history (`layering_history`).
LAYERING_FILE = "layering.csv"


def layering_history(run_dir: str | Path, engine: str) -> pd.DataFrame:
    """ψ_z (`harness.dem.order`) of every kept checkpoint and every snapshot of a run, by time.

    Checkpoints are read back by the engine when it can (LAMMPS: ``checkpoint_heights``), so a
    run checked only from some time on (or never, before the check existed) still shows when it
    crystallized. Columns: source (checkpoint | snapshot), t, psi, spacing, n_core, ordered."""
    import tempfile as _tmp

    from harness.dem import order
    from harness.snapshot import load_snapshot

    run_dir = Path(run_dir)
    rows = []
    eng = None
    try:
        n_base = int((json.loads((run_dir / "provenance.json").read_text()).get("effective_scenario") or {})
                     .get("n_base", 1))
    except (OSError, ValueError):
        n_base = 1
    top = order.base_top(n_base)
    if engine == "lammps":
        from harness.dem.lammps import LammpsEngine

        eng = LammpsEngine()
    if eng is not None and eng.available():
        with _tmp.TemporaryDirectory() as w:
            for ck in sorted((run_dir / "checkpoints").glob("ckpt_*")):
                try:
                    t, z = eng.checkpoint_heights(ck, Path(w))
                except (ValueError, OSError, subprocess.SubprocessError):
                    continue  # an unreadable checkpoint is one missing point of the history
                rows.append(dict(source="checkpoint", t=t, **_lay_row(order.layering(z, top))))
    parts, snaps = window(run_dir)
    for c in parts:  # snapshots kept as partial averages carry their layering
        rows += [dict(source="snapshot", **r) for r in c.meta().get("layering", [])]
    for sp in snaps:
        try:
            s = load_snapshot(sp)
        except ValueError:
            continue
        rows.append(dict(source="snapshot", t=float(s.time), **_lay_row(order.layering(s.pos[~s.fixed, 2], top))))
    cols = ["source", "t", "psi", "spacing", "n_core", "ordered"]
    return pd.DataFrame(rows, columns=cols).sort_values("t", kind="stable").reset_index(drop=True)


def _lay_row(lay) -> dict:
    d = lay.to_dict()
    return {k: d[k] for k in ("psi", "spacing", "n_core", "ordered")}


def coarse_grain_run(run_dir: str | Path, sidewalls: bool, lz: float, stride: int = 1) -> dict[str, pd.DataFrame]:
    """CG profiles of a run's averaging window at the widths of `WIDTHS` (paper Sec. 2.2), as
    DataFrames: of its snapshots, or, where they were not kept, of its partial averages
    (`harness.dem.chunks`, written by `reduce_to_chunk`) and the snapshots after them, combined
    (`harness.cg.combine.combine_frames`). Each frame's ``attrs`` carry the CG summary (base
    scalars included). ``stride``: every stride-th snapshot of the window (sidewall runs: a yz CG
    of 10⁴ spheres costs ~25 s a snapshot)."""
    parts, snaps = window(run_dir)
    snaps = snaps[::max(1, int(stride))]
    if not parts and not snaps:
        raise RuntimeError(f"no snapshots in {run_dir}")
    axis = "yz" if sidewalls else "z"
    frames = _chunk_frames(parts)
    if snaps:
        frames.append(_coarse_grain(snaps, axis, lz, parts[0].meta()["grids"] if parts else None)[0])
    return _combine_widths(frames)


#: Widths computed for a spanwise-averaged (yz, sidewall) run: the ladder's w = 0.5 and 0.25 d
#: serve the sharp base values handed to EKT, which only the no-sidewall scenes have.
YZ_WIDTHS = ("w1", "w1_raw", "w01")


def _chunk_frames(parts) -> list[dict[str, pd.DataFrame]]:
    """The profiles of partial averages (`harness.dem.chunks`) on the exact grids of the window's
    first one (a CSV keeps 8 digits of a grid)."""
    frames = [read_profiles(c.path) for c in parts]
    for f in frames:
        for k, (lo, hi, n) in parts[0].meta()["grids"].items():
            f[k]["z"] = np.linspace(lo, hi, int(n))
    return frames


def _coarse_grain(snaps: list[Path], axis: str, lz: float, grids: dict | None = None):
    """(frames, grids) of snapshot files at the `WIDTHS`. Without ``grids``: w = 1 d on 400
    points over the CG's default grid (it covers every kernel's support, so the energy flux
    vanishes at its ends, as the energy budget needs); w = 0.1 d resolves the layering, so its
    grid spacing is w/2 and it covers only the flow (z from 0 to 3 d above the w = 1 free
    surface). ``grids`` ({name: [lo, hi, points]}) fixes them (a later part of one window)."""
    from harness import coarse_grain as cg

    def at(name: str, lo_hi_n) -> pd.DataFrame:
        w, correct, _ = WIDTHS[name]
        z_range, points = (None, 400) if lo_hi_n is None else ((lo_hi_n[0], lo_hi_n[1]), int(lo_hi_n[2]))
        return cg.coarse_grain_series(snaps, axis=axis, w=w, points=points, correct_scale=correct, z_range=z_range)

    g = grids or {}
    w1 = at("w1", g.get("w1"))
    if "w01" not in g:
        h = compare.free_surface(w1["z"].to_numpy(), w1["nu"].to_numpy())
        top = min(lz, (h if math.isfinite(h) else lz) + 3.0)
        g = dict(g, w01=[0.0, top, int(top / 0.05) + 1])
    frames = {"w1": w1, "w1_raw": at("w1_raw", g.get("w1_raw")), "w01": at("w01", g["w01"])}
    if axis != "yz":
        frames.update(w05=at("w05", g.get("w05", g["w01"])), w025=at("w025", g.get("w025", g["w01"])))
    used = {k: [float(f.attrs["zmin"]), float(f.attrs["zmax"]), len(f)] for k, f in frames.items()}
    return frames, used


def _state(run_dir: Path) -> dict:
    try:
        return json.loads((Path(run_dir) / "state.json").read_text())
    except (OSError, ValueError):
        return {}


def window(run_dir: str | Path) -> tuple[list, list[Path]]:
    """(chunks, snapshot files) of the run's averaging window (`harness.dem.chunks.window` of its
    state; every snapshot file for a run without one)."""
    from harness.dem import chunks

    return chunks.window(Path(run_dir), _state(Path(run_dir)))


def _scene_of(run_dir: Path) -> dict:
    """sidewalls, lz, n_base of a run's effective scene: its ``scene.json`` (written when the run
    starts), the ``effective_scenario`` of an earlier provenance.json, or the scene of the LAMMPS
    input sidecar (runs started before scene.json was written)."""
    from harness.dem.lammps.engine import SCENE_SIDECAR
    from harness.dem.run import SCENE_FILE

    for name, key in ((SCENE_FILE, None), ("provenance.json", "effective_scenario"), (SCENE_SIDECAR, "scenario")):
        try:
            d = json.loads((run_dir / name).read_text())
        except (OSError, ValueError):
            continue
        d = d.get(key) if key else d
        if d:
            return {"sidewalls": bool(d.get("sidewalls", False)), "lz": float(d.get("lz", 60.0)),
                    "n_base": int(d.get("n_base", 1))}
    raise ValueError(f"{run_dir}: neither {SCENE_FILE} nor provenance.json names the effective scene")


#: Fewest snapshots a partial average is made of (the blocking estimator needs 4 blocks).
MIN_CHUNK_SNAPSHOTS = 4


def reduce_to_chunk(run_dir: str | Path, upto: int | None = None, log: Callable[[str], None] = print):
    """Reduce the averaging window's snapshots not yet in a chunk, up to index ``upto`` (default:
    the state's ``snapshot_index``), to one partial average (`harness.dem.chunks`): the CG
    profiles at the `WIDTHS` (grids fixed by the window's first chunk), the stopping rule's slab
    statistics and the snapshots' layering. Returns the chunk, or None (not averaging, or fewer
    than `MIN_CHUNK_SNAPSHOTS` new snapshots). Raises ValueError when a snapshot of the range is
    missing."""
    import time

    from harness.dem import chunks, order
    from harness.dem import profiles as slab
    from harness.snapshot import load_snapshot

    run_dir = Path(run_dir)
    st = _state(run_dir)
    if st.get("phase") != "average":
        log(f"{run_dir}: not averaging (phase {st.get('phase')!r}): nothing to reduce")
        return None
    i0 = chunks.window_start(st, run_dir)
    i1 = int(st["snapshot_index"] if upto is None else upto)
    parts = chunks.contiguous(run_dir, i0, i1)
    at = parts[-1].i1 if parts else i0
    files = chunks.snapshot_files(run_dir, at, i1)
    if len(files) < i1 - at:
        missing = sorted(set(range(at, i1)) - set(files))
        raise ValueError(f"{run_dir}: snapshots {missing[:5]}{'...' if len(missing) > 5 else ''} of the window "
                         f"[{at}, {i1}) are missing: cannot reduce them")
    if i1 - at < MIN_CHUNK_SNAPSHOTS:
        log(f"{run_dir}: {i1 - at} new snapshot(s) since the last chunk (fewer than {MIN_CHUNK_SNAPSHOTS}): "
            "no chunk written")
        return None
    paths = [files[i] for i in range(at, i1)]
    sc = _scene_of(run_dir)
    frames, grids = _coarse_grain(paths, "yz" if sc["sidewalls"] else "z", sc["lz"],
                                  parts[0].meta()["grids"] if parts else None)
    top = order.base_top(sc["n_base"])
    lay = []
    for p in paths:
        s = load_snapshot(p)
        lay.append(dict(t=float(s.time), **_lay_row(order.layering(s.pos[~s.fixed, 2], top))))
    meta = {"n_snapshots": len(paths), "t_first": frames["w1"].attrs["t_first"],
            "t_last": frames["w1"].attrs["t_last"], "grids": grids, "cg_code": cg_code(), "layering": lay,
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}

    def files_of(stage: Path) -> None:
        write_profiles(stage, frames)
        (stage / chunks.SLAB).write_text(json.dumps(slab.slab_stats(paths)) + "\n")
        np.savez_compressed(stage / chunks.SERIES, **slab.slab_series(paths))

    c = chunks.write_chunk(run_dir, at, i1, meta, files_of)
    log(f"{run_dir}: snapshots [{at}, {i1}) (t {meta['t_first']:.1f}-{meta['t_last']:.1f}) kept as {c.path.name}")
    return c


#: File of an entry holding its window's per-snapshot slab profiles (`harness.dem.profiles.slab_series`).
SERIES_FILE = "slab_series.npz"


def window_series(run_dir: str | Path) -> dict[str, np.ndarray] | None:
    """The slab series (`harness.dem.profiles.slab_series`) of a run's whole averaging window: of its
    partial averages (each keeps its own) and the snapshots after them; None when a partial
    average written before series were kept leaves a gap (a partial series would pass for the window)."""
    from harness.dem import profiles as slab

    parts, snaps = window(run_dir)
    got = [c.series() for c in parts]
    if any(g is None for g in got) or not (got or snaps):
        return None
    if snaps:
        got.append(slab.slab_series(snaps))
    return slab.join_series(got)


def combined_cg_code(parts, with_snapshots: bool) -> str:
    """The CG code of profiles combined from partial averages (each carries the code that made
    it) and, with ``with_snapshots``, snapshots coarse-grained now: that code when all agree, else
    ``mixed:`` and the sorted codes (so the report labels the entry as made by an earlier CG)."""
    codes = {str(c.meta().get("cg_code") or "unknown") for c in parts}
    if with_snapshots or not parts:
        codes.add(cg_code())
    return codes.pop() if len(codes) == 1 else "mixed:" + ",".join(sorted(codes))


#: File of an entry holding each width's CG summary (``DataFrame.attrs``: grid, base scalars).
ATTRS_FILE = "cg_attrs.json"


def write_profiles(d: Path, profiles: dict[str, pd.DataFrame]) -> list[str]:
    """Write the profiles (8 significant digits) and their CG summaries into ``d``; returns the names."""
    names = []
    for name, df in profiles.items():
        atomic_write_text(d / WIDTHS[name][2], df.to_csv(index=False, float_format="%.8g"))
        names.append(WIDTHS[name][2])
    atomic_write_text(d / ATTRS_FILE, json.dumps({k: dict(v.attrs) for k, v in profiles.items()}, indent=1,
                                                 default=str) + "\n")
    return names + [ATTRS_FILE]


def read_profiles(d: Path) -> dict[str, pd.DataFrame]:
    """The profiles written by `write_profiles` (with their ``attrs``)."""
    try:
        attrs = json.loads((d / ATTRS_FILE).read_text())
    except (OSError, ValueError):
        attrs = {}
    out = {}
    for k, v in WIDTHS.items():
        if (d / v[2]).exists():
            out[k] = pd.read_csv(d / v[2])
            out[k].attrs.update(attrs.get(k, {}))
    return out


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


#: Beside an entry filed under another id than the one its provenance names: from where, and why.
RELABEL_FILE = "relabel.json"
#: Beside an entry: its base plane, glued and trapped spheres (`harness.dem.base_plane`).
BASE_PLANE_FILE = "base_plane.json"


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


@dataclass
class Entry:
    """One committed DEM run: its records and (unless legacy) its coarse-grained profiles."""

    path: Path
    scenario: str
    engine: str
    fidelity: str
    provenance: dict[str, Any]
    status: dict[str, Any]
    profiles: dict[str, pd.DataFrame] = field(default_factory=dict)
    key: str | None = None
    cg_code: str | None = None
    legacy: bool = False

    @functools.cached_property
    def energy(self) -> pd.DataFrame | None:
        p = self.path / "energy.csv"
        return pd.read_csv(p) if p.exists() else None

    @functools.cached_property
    def series(self) -> dict[str, np.ndarray] | None:
        """The window's per-snapshot slab profiles (`SERIES_FILE`), for entries exported since they are kept."""
        p = self.path / SERIES_FILE
        if not p.exists():
            return None
        with np.load(p) as f:
            return {k: f[k] for k in f.files}


def _legacy_dir(results_root: Path, fidelity: str, engine: str, scenario: str) -> Path | None:
    """``dem_<fidelity>/<scenario>/`` of the first committed runs (no engine level, no profiles)."""
    d = layout.legacy_entry_dir(results_root, fidelity, scenario)
    try:
        prov = json.loads((d / "provenance.json").read_text())
    except (OSError, ValueError):
        return None
    return d if prov.get("engine", "yade") == engine else None


class CorruptEntry(ValueError):
    """A committed entry whose files do not match its manifest (the message names them)."""


def manifest_problems(d: str | Path) -> list[str]:
    """What is wrong with the manifest of entry ``d``: each listed file missing or with another
    sha256 than recorded, or the manifest unreadable; [] for an intact entry."""
    d = Path(d)
    try:
        man = json.loads((d / "manifest.json").read_text())
        files = dict(man.get("files", {}))
    except (OSError, ValueError, TypeError, AttributeError) as exc:
        return [f"{d / 'manifest.json'}: unreadable ({type(exc).__name__}: {exc})"]
    out = []
    for name, digest in sorted(files.items()):
        try:
            got = sha256_bytes((d / name).read_bytes())
        except OSError:
            out.append(f"{d / name}: missing (listed in manifest.json)")
            continue
        if got != digest:
            out.append(f"{d / name}: sha256 {got[:12]}... differs from manifest.json's {str(digest)[:12]}...")
    return out


def load_entry(results_root: str | Path, fidelity: str, engine: str, scenario: str,
               strict: bool = False) -> Entry | None:
    """The committed entry of (fidelity, engine, scenario) if present and intact, else None.

    An entry with a manifest that its files do not match is not used; with ``strict`` that raises
    `CorruptEntry` naming each file and its checksum instead of returning None."""
    d = entry_dir(results_root, fidelity, engine, scenario)
    man = read_manifest(d) if (d / "manifest.json").exists() else None
    if man is None and strict and (d / "manifest.json").exists():
        problems = manifest_problems(d)
        raise CorruptEntry(f"corrupt DEM entry {d}: " + "; ".join(problems or ["manifest does not verify"]))
    if man is not None:
        pay = man.get("payload", {})
        try:
            prov = json.loads((d / "provenance.json").read_text())
            status = json.loads((d / "status.json").read_text())
            profiles = read_profiles(d)
        except (OSError, ValueError, pd.errors.ParserError):
            return None
        return Entry(d, scenario, engine, fidelity, prov, status, profiles, man.get("key"), pay.get("cg_code"))
    legacy = _legacy_dir(Path(results_root), fidelity, engine, scenario)
    if legacy is None:
        return None
    try:
        prov = json.loads((legacy / "provenance.json").read_text())
        status = json.loads((legacy / "status.json").read_text())
    except (OSError, ValueError):
        return None
    return Entry(legacy, scenario, engine, fidelity, prov, status, legacy=True)


def entry_of(results_root: str | Path, fidelity: str, engine: str, sc) -> tuple[Entry | None, str | None]:
    """(entry, None) when the committed entry filed under ``sc.id`` is a run of the scene ``sc`` as
    the level ``fidelity`` runs it; (None, why) when it ran another scene (e.g. another base:
    an entry is evidence only about the scene it simulated, `Scenario.dem_mismatch`); (None, None)
    when there is no intact entry. An entry whose provenance records no effective scenario (the
    oldest layout) is taken as filed."""
    from harness.dem import fidelity as fid

    e = load_entry(results_root, fidelity, engine, sc.id)
    if e is None:
        d = entry_dir(results_root, fidelity, engine, sc.id)
        problems = manifest_problems(d) if (d / "manifest.json").exists() else []
        if problems:  # present but corrupt: say so, instead of reporting "no DEM data"
            return None, (f"the committed entry {d} does not match its manifest and is not used: "
                          + "; ".join(problems[:3]))
        return None, None
    ran = e.provenance.get("effective_scenario")
    if not ran or not hasattr(sc, "dem_mismatch"):  # unrecorded, or not a scene object: nothing to check
        return e, None
    try:
        want = fid.get(fidelity).apply(sc)
    except (KeyError, ValueError):
        want = sc
    diff = want.dem_mismatch(ran)
    if diff:
        return None, (f"the committed entry {e.path} ran another scene than {sc.id} at {fidelity} "
                      f"({'; '.join(diff)}): not used")
    return e, None


def list_entries(results_root: str | Path = RESULTS_DIR) -> list[tuple[str, str, str]]:
    """(fidelity, engine, scenario) of every committed entry, legacy layout included."""
    out = set()
    for lev in sorted(Path(results_root).glob("dem_*")):
        fid = lev.name[4:]
        for p in lev.glob("*/*/provenance.json"):
            out.add((fid, p.parent.parent.name, p.parent.name))
        for p in lev.glob("*/provenance.json"):
            try:
                eng = json.loads(p.read_text()).get("engine", "yade")
            except (OSError, ValueError):
                continue
            out.add((fid, eng, p.parent.name))
    return sorted(out)


#: Named variants of the data set: ``validation/results/variants/<name>/dem_<level>/…``, runs that
#: answer a side question (e.g. a continuation path) and must not stand in for a scene's entry.
VARIANTS_DIR = layout.VARIANTS_DIR


def _slab_T_valid(core: dict, prov: dict) -> bool:
    """Whether a run's stopping-rule core T (and so its max rel. s.e.) means temperature: always
    without sidewalls; between them only if measured about the local mean velocity throughout
    (`harness.dem.profiles`; older sidewall records counted the spanwise shear)."""
    from harness.dem.profiles import T_ABOUT_SPANWISE_BINS

    walls = bool((prov.get("effective_scenario") or {}).get("sidewalls"))
    return not walls or core.get("T_about") == T_ABOUT_SPANWISE_BINS


def _cg_core(e: Entry) -> dict[str, float]:
    """h and core ν, u, T of an entry's w = 1 d (eq. 17) profile (`harness.dem.agreement`: what
    the comparisons use), with the worst relative s.e. of the three; {} without profiles."""
    from harness.dem import agreement

    if "w1" not in e.profiles:
        return {}
    q = agreement.profile_quantities(e.profiles["w1"])
    core = ("nu_core", "u_core", "T_core")
    rel = [r for v, se in (q[k] for k in core) if v and math.isfinite(r := se / abs(v))]
    return {"cg_h": q["h"][0], **{f"cg_{k}": q[k][0] for k in core}, "cg_max_core_relse": max(rel) if rel else None}


def series_errors(e: Entry) -> dict[str, Any]:
    """From the entry's slab series (`Entry.series`): each core field's correlation time
    (``nu_core_tau``, ``u_core_tau``, ``T_core_tau``, (d/g)^½) and ``core_se_converged``, whether
    blocking found its plateau for all three (where not, the s.e. is that of its largest blocks
    and is biased low: a window of fewer than ~20 correlation times). None without a series."""
    from harness.dem import profiles as slab

    keys = [f"{k}_core_tau" for k in slab.SERIES_FIELDS]
    if e.series is None:
        return dict.fromkeys(keys + ["core_se_converged"])
    c = slab.core_series(e.series)
    conv = [c[f"{k}_converged"] for k in slab.SERIES_FIELDS]
    return {**{f"{k}_core_tau": c[f"{k}_tau"] for k in slab.SERIES_FIELDS},
            "core_se_converged": None if None in conv else all(conv)}


def window_drift(e: pd.DataFrame | None, t_end: float | None, t_averaged: float | None, level: str) -> dict[str, Any]:
    """Is the averaging window itself stationary? `harness.dem.steady.window_verdict` of KE and h
    over the whole window [t_end − t_averaged, t_end] of the energy series ``e`` (t, KE, h) at the
    level's ``steady_tol``: ``avg_ke_drift`` and ``avg_ke_drift_ci``, KE's drift over the window
    (fitted trend × length) and its 90 % half-width, both relative to the mean KE;
    ``avg_window_verdict``, the window's class (steady / drifting / open), ``avg_window_steady``,
    whether it is steady, and ``avg_ke_tau``, KE's correlation time over the window ((d/g)^½, after
    removing a quadratic trend; `harness.dem.steady.correlation_time`). None where the run did not
    average or has no series."""
    from harness.dem import fidelity, steady

    none = {"avg_ke_drift": None, "avg_ke_drift_ci": None, "avg_window_steady": None, "avg_window_verdict": None,
            "avg_ke_tau": None}
    if not t_averaged or t_end is None or e is None:
        return none
    w = e[e["t"] >= float(t_end) - float(t_averaged) - 1e-9]
    t = w["t"].to_numpy(float)
    if len(t) < 2 or not t[-1] > t[0]:
        return none
    v = steady.window_verdict(t, {"KE": w["KE"].to_numpy(float), "h": w["h"].to_numpy(float)},
                              fidelity.get(level).steady_tol)
    rec = v["series"].get("KE") or {}
    return {"avg_ke_drift": rec.get("drift"), "avg_ke_drift_ci": rec.get("ci_half"),
            "avg_window_steady": None if v["verdict"] is None else v["verdict"] == "steady",
            "avg_window_verdict": v["verdict"], "avg_ke_tau": rec.get("tau")}



def _start_label(src: dict, engine: str) -> str:
    """How an entry's run started, in words: rest, another run's end state, or a continuum solution."""
    if not src:
        return "rest"
    if src.get("continuum"):
        return f"continuum {src['continuum']} ({src.get('top')} top, h = {float(src.get('h') or 0):.1f})"
    return f"{src.get('engine', engine)} {src.get('scenario')}/{src.get('fidelity')} at t = {float(src.get('t', 0)):.0f}"


def catalog(results_root: str | Path = RESULTS_DIR) -> dict[str, Any]:
    """Every committed entry (and every variant's) as report rows, plus the layering series.

    Returns {"rows": [...], "layering": {label: {t, psi, t_ke, ke}}}: one row per entry with
    its set ("main" or the variant's name), level, engine, scenario, status, time to steady
    state, time averaged, cost, the stopping rule's slab core values with their relative s.e., the
    last ψ_z check, the core of the w = 1 d profile (``cg_*``, `_cg_core`), the CG code that made
    the profiles (``cg_code``, ``cg_current``: whether it is today's) and whether the averaging window
    itself is stationary (``avg_ke_drift``, ``avg_window_steady``: `window_drift`)."""
    results_root = Path(results_root)
    sets = [("main", results_root)] + [(p.name, p) for p in sorted((results_root / VARIANTS_DIR).glob("*"))
                                       if p.is_dir()]
    rows, lay = [], {}
    today = cg_code()
    for name, root in sets:
        for fid, eng, sid in list_entries(root):
            e = load_entry(root, fid, eng, sid)
            if e is None:
                continue
            st, prov = e.status, e.provenance
            core = st.get("core") or {}
            layer = st.get("layering") or {}
            src = prov.get("start_from") or {}
            t_ok = _slab_T_valid(core, prov)
            rows.append({"set": name, "level": fid, "engine": eng, "scenario": sid, "status": st.get("status"),
                         "start": _start_label(src, eng),
                         "t_steady": st.get("t_steady"), "t_averaged": st.get("t_averaged"),
                         "n_snapshots": st.get("n_snapshots"), "steps": st.get("steps"), "wall_s": st.get("wall_s"),
                         "nu_core": core.get("nu_core"), "T_core": core.get("T_core") if t_ok else None,
                         "u_core": core.get("u_core"),
                         # the same stopping-rule values under names that say their estimator (the
                         # plain names are kept: the table's columns are a contract)
                         "slab_nu_core": core.get("nu_core"), "slab_T_core": core.get("T_core") if t_ok else None,
                         "slab_u_core": core.get("u_core"), "slab_u_b": core.get("u_b"),
                         "max_core_relse": core.get("max_core_relse") if t_ok else None, "psi_z": layer.get("psi"),
                         "t_ordered": layer.get("t_ordered"), **_cg_core(e), "cg_code": e.cg_code,
                         "cg_current": e.cg_code == today if e.cg_code else None,
                         **window_drift(e.energy, prov.get("t_end"), st.get("t_averaged"), fid),
                         **series_errors(e)})
            series = _layering_series(e)
            if series is not None:
                lay[f"{sid} {fid} {eng}" + ("" if name == "main" else f" ({name})")] = series
    return {"rows": rows, "layering": lay, "in_progress": in_progress(results_root)}


#: Where `scripts/dem_resume_bundle` keeps runs still going when a session stops.
RESUME_DIR = layout.RESUME_DIR


def bundled_runs(results_root: str | Path = RESULTS_DIR) -> list[tuple[str, str, str, Path, dict[str, Any]]]:
    """(engine, scenario, level, run directory, saved state) of every run in the resume bundle."""
    out = []
    for st_path in sorted((Path(results_root) / RESUME_DIR).glob("*/*/*/state.json")):
        try:
            st = json.loads(st_path.read_text())
        except (OSError, ValueError):
            continue
        eng, sid, fid = st_path.parent.relative_to(Path(results_root) / RESUME_DIR).parts
        out.append((eng, sid, fid, st_path.parent, st))
    return out


def in_progress(results_root: str | Path = RESULTS_DIR) -> list[dict[str, Any]]:
    """Runs kept in the resume bundle (not finished yet), one row each, from their saved state:
    phase, time, time since tilt and averaged so far, the averaging window's snapshots and how
    many of them are kept as partial averages, cost so far, the core's worst relative s.e., and
    the level's averaging cap and tolerance (``avg_t_max``, ``avg_tol``: averaging stops at the
    first of the two)."""
    from harness.dem import chunks

    rows = []
    for eng, sid, fid, run, st in bundled_runs(results_root):
        t = float(st.get("t") or 0.0)
        avg = st.get("phase") == "average" and st.get("t_avg0") is not None
        i0 = chunks.window_start(st, run)
        rows.append({"level": fid, "engine": eng, "scenario": sid, "phase": st.get("phase"), "t": t,
                     "t_flow": t - st["t_tilt"] if st.get("t_tilt") is not None else None,
                     "t_averaged": t - st["t_avg0"] if avg else None,
                     "window_snapshots": st.get("snapshot_index", 0) - i0 if avg else None,
                     "kept_as_chunks": sum(c.n for c in chunks.contiguous(run, i0, st.get("snapshot_index", 0)))
                     if avg else None,
                     "t_steady": st.get("t_steady"), "start": _start_label(st.get("start_from") or {}, eng),
                     "averaging_restarts": len(st.get("avg_restarts", [])), "steps": st.get("steps"),
                     "wall_s": st.get("wall_s"), "max_core_relse": (st.get("core") or {}).get("max_core_relse"),
                     "avg_t_max": _avg_cap(fid), "avg_tol": _avg_cap(fid, "avg_tol")})
    return rows


def _avg_cap(level: str, field: str = "avg_t_max") -> float | None:
    """The averaging cap (or tolerance) of a fidelity level, None for an unknown level."""
    from harness.dem import fidelity

    try:
        return float(getattr(fidelity.get(level), field))
    except (KeyError, ValueError):
        return None


def partial_profiles(run_dir: str | Path, state: dict[str, Any]) -> dict[str, pd.DataFrame] | None:
    """CG profiles (`WIDTHS`) of a run still averaging, combined from the partial averages of its
    window kept so far (`harness.dem.chunks`; a bundled run keeps no snapshots, and no snapshot is
    coarse-grained here), or None when it is not averaging or keeps no partial average from the
    window's start. ``attrs``: ``n_snapshots``, ``t_first``, ``t_last`` of what they hold and
    ``cg_code`` (`combined_cg_code`)."""
    from harness.cg.combine import combine_frames
    from harness.dem import chunks

    run_dir = Path(run_dir)
    if state.get("phase") != "average":
        return None
    parts = chunks.contiguous(run_dir, chunks.window_start(state, run_dir), state.get("snapshot_index", 0))
    if not parts:
        return None
    frames = _chunk_frames(parts)
    out = _combine_widths(frames)
    for f in out.values():
        f.attrs["cg_code"] = combined_cg_code(parts, False)
    return out


def _layering_series(e: Entry) -> dict[str, Any] | None:
    """ψ_z checks (the entry's layering.csv, else the provenance's live checks) and its KE series."""
    p = e.path / LAYERING_FILE
    if p.exists():
        df = pd.read_csv(p)
        t, psi = df["t"].to_numpy(), df["psi"].to_numpy()
    else:
        recs = e.provenance.get("layering") or []
        t = [r["t"] for r in recs]
        psi = [r["psi"] for r in recs]
    if len(t) < 2:
        return None
    en = e.energy
    step = max(1, len(en) // 2000) if en is not None else 1
    return {"t": list(t), "psi": list(psi), "t_ke": [] if en is None else en["t"].to_numpy()[::step].tolist(),
            "ke": [] if en is None else en["KE"].to_numpy()[::step].tolist()}


#: Scenario variants (``validation/scenarios/variants/*.toml``): a variant's id is its parent
#: scene's id plus a suffix (``en0.7-th24-base130`` varies ``en0.7-th24``).
VARIANT_SCENARIOS = Path(__file__).resolve().parent / "scenarios" / "variants"


def variant_scenarios(parent_ids, variants_dir: str | Path | None = None) -> list[tuple[Any, str]]:
    """(scenario, parent id) of every scenario variant in ``variants_dir`` (default
    `VARIANT_SCENARIOS`) whose id extends one of ``parent_ids`` by ``-suffix`` (the parent: the
    longest such id)."""
    from harness import scenarios as sc_mod

    d = Path(VARIANT_SCENARIOS if variants_dir is None else variants_dir)
    if not d.is_dir():
        return []
    out = []
    for sc in sc_mod.load_all(d):
        parents = [p for p in parent_ids if sc.id.startswith(p + "-")]
        if parents:
            out.append((sc, max(parents, key=len)))
    return out


def variant_profiles(parent_ids, fidelity: str, engines, results_root: str | Path = RESULTS_DIR,
                     variants_dir: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """{variant id: {parent, engine, status, profile (w = 1 + eq. 17), description}} of every
    scenario variant (`variant_scenarios`) whose committed entry at ``fidelity`` has profiles."""
    out = {}
    for sc, parent in variant_scenarios(parent_ids, variants_dir):
        for eng in engines:
            e, _ = entry_of(results_root, fidelity, eng, sc)
            if e is not None and "w1" in e.profiles:
                out[sc.id] = {"parent": parent, "engine": eng, "status": e.status.get("status"),
                              "profile": e.profiles["w1"], "description": sc.description}
                break
    return out
