"""The data set's catalog for the report: one row per committed entry (its level, engine, window,
standard errors, drift of its window, layering, the CG that made it) and the runs in progress.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from harness.dem.starts import end_times, start_kind

from .files import LAYERING_FILE, RESULTS_DIR, VARIANTS_DIR
from .identity import cg_code
from .entry import Entry, list_entries, load_entry
from .resume import _start_label, in_progress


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
    starts = []  # per row: its start record, the scene and engine its run had, its end time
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
                         "start": _start_label(src, eng), "start_kind": None,  # below, once every end is known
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
            starts.append((src, prov.get("scenario") or sid, prov.get("engine") or eng, prov.get("t_end")))
            series = _layering_series(e)
            if series is not None:
                lay[f"{sid} {fid} {eng}" + ("" if name == "main" else f" ({name})")] = series
    # the kind of each start, once every entry's end time is known (a start at the end of an entry
    # of the same filed scene is that entry's own end state, whatever its run was called)
    ends = end_times(((r["level"], r["engine"], r["scenario"]), t_end) for r, (*_, t_end) in zip(rows, starts))
    for r, (src, run_sid, run_eng, _) in zip(rows, starts):
        r["start_kind"] = start_kind(src, run_sid, r["level"], run_eng, ends.get((r["level"], r["engine"], r["scenario"]), ()))
    return {"rows": rows, "layering": lay, "in_progress": in_progress(results_root)}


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
