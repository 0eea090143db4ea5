"""Per-scenario comparisons of ``harness validate``: model against DEM, route against route,
engine against engine, and the DEM-side analyses (sidewall μ_w, energy budget, measured top).

Units d = ρ_p = g = 1. Pure functions of stage results (plain dicts and DataFrames); the physics
of the DEM-side analyses lives in the coarse-graining layer (`harness.energy_budget`,
`harness.top_layer`) and is only called here. A missing analysis module gives a row with status
"not_run" and says so, never an exception.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from . import compare


def region_errors(dem: dict[str, Any], routes: dict[str, dict[str, Any]]) -> dict[str, Any]:
    prof = dem.get("profile")
    if prof is None:
        return {}
    return {r: compare.region_errors(prof, v["profile"]) for r, v in routes.items() if v.get("profile") is not None}


def bvp_vs_fipy(routes: dict[str, dict[str, Any]]) -> dict[str, float] | None:
    b, f = routes.get("bvp", {}), routes.get("fipy", {})
    if b.get("profile") is None or f.get("profile") is None:
        return None
    return compare.profile_difference(f["profile"], b["profile"])


def engine_agreement(dems: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Core ν, u, T, u_b, Q_b of two engines' profiles, difference in units of the combined s.e.

    Only steady runs ("ok") are compared at steady state; a pair with a non-steady run is
    reported with its statuses and the table marked ``steady = False``.
    """
    from harness.dem import agreement

    frames = {e: d["profile"] for e, d in dems.items() if d.get("profile") is not None}
    if len(frames) != 2:
        return {"status": "not_run", "message": "both engines need a DEM profile", "rows": []}
    steady = all(d.get("status") == "ok" for d in dems.values())
    rows = [{**r, "steady": steady} for r in agreement.agreement_table(frames)]
    return {"status": "ok", "rows": rows, "cost": agreement.cost_table(dict(dems)), "steady": steady}


def committed_engine_agreement(results_root=None) -> dict[str, Any]:
    """`engine_agreement` for every level and scenario of the committed data set with entries
    (and w = 1 profiles) from both engines: {"rows", "cost"}, each row with ``level``, ``scenario``
    and ``window_<engine>`` (each run's averaging window: steady / drifting / open,
    `dataset.window_drift`) added, and "profiles": {(level, scenario): {engine: w = 1 profile}}."""
    from . import dataset

    root = dataset.RESULTS_DIR if results_root is None else results_root
    groups: dict[tuple[str, str], dict[str, Any]] = {}
    for fid, eng, sid in dataset.list_entries(root):
        e = dataset.load_entry(root, fid, eng, sid)
        if e is not None and "w1" in e.profiles:
            w = dataset.window_drift(e.energy, e.provenance.get("t_end"), e.status.get("t_averaged"), fid)
            groups.setdefault((fid, sid), {})[eng] = {"profile": e.profiles["w1"], **e.status,
                                                      "ranks": e.provenance.get("engine_threads"),
                                                      "segments": e.provenance.get("segments"),
                                                      "window": w["avg_window_verdict"]}
    out: dict[str, Any] = {"rows": [], "cost": [], "profiles": {}}
    for (fid, sid), dems in sorted(groups.items()):
        if len(dems) == 2:
            ea = engine_agreement(dems)
            windows = {f"window_{e}": d["window"] for e, d in sorted(dems.items())}
            out["rows"] += [{"level": fid, "scenario": sid, **r, **windows} for r in ea["rows"]]
            out["cost"] += [{"level": fid, "scenario": sid, **r} for r in ea["cost"]]
            out["profiles"][(fid, sid)] = {e: d["profile"] for e, d in sorted(dems.items())}
    return out


def window_repeats(results_root=None) -> dict[str, Any]:
    """The same flow over two averaging windows: each entry of a named set of the data set
    (``variants/<set>/dem_<level>/<engine>/<scenario>``) whose level, engine and scenario has a main
    entry too, against it (`harness.dem.agreement.agreement_table`, z = Δ/σ). Two windows of one
    steady flow differ only by noise, so |z| ≤ 3 here tests the block-averaging standard errors
    themselves (too small an estimate shows as large z). {"rows": each row adds ``set``, ``level``,
    ``engine``, ``scenario``, the two windows' ``t_main``/``t_repeat`` ([start, end] (d/g)^½) and verdicts
    ``window_main``/``window_repeat`` (`dataset.window_drift`); the values are ``main`` and ``repeat``}."""
    from harness.dem import agreement

    from . import dataset

    root = Path(dataset.RESULTS_DIR if results_root is None else results_root)
    rows: list[dict[str, Any]] = []
    windows: dict[tuple[str, str, str], dict[str, Any]] = {}  # (level, engine, scenario) -> {key: profile}
    for set_dir in sorted((root / dataset.VARIANTS_DIR).glob("*")):
        for fid, eng, sid in dataset.list_entries(set_dir) if set_dir.is_dir() else []:
            a, b = dataset.load_entry(root, fid, eng, sid), dataset.load_entry(set_dir, fid, eng, sid)
            if a is None or b is None or "w1" not in a.profiles or "w1" not in b.profiles:
                continue
            if a.key == b.key:  # the same run's window (a copy kept before it was averaged again): no repeat
                continue
            windows.setdefault((fid, eng, sid), {a.key: a.profiles["w1"]})[b.key] = b.profiles["w1"]
            extra = {"set": set_dir.name, "level": fid, "engine": eng, "scenario": sid}
            for key, e in (("main", a), ("repeat", b)):
                t_end, t_avg = e.provenance.get("t_end"), e.status.get("t_averaged")
                extra[f"t_{key}"] = (f"[{float(t_end) - float(t_avg):.0f}, {float(t_end):.0f}]"
                                     if t_end is not None and t_avg else None)
                extra[f"window_{key}"] = dataset.window_drift(e.energy, t_end, t_avg, fid)["avg_window_verdict"]
            table = agreement.agreement_table({"main": a.profiles["w1"], "repeat": b.profiles["w1"]})
            rows += [{**extra, **r} for r in with_wandering_errors(table, se_factors(a.path), se_factors(b.path))]
    return {"rows": rows, "spread": window_spread(windows)}


def se_factors(entry_dir: Path) -> dict[str, float]:
    """Per core quantity (nu_core, u_core, T_core, and u_b from the slab at z_b), the ratio of
    the slowly-wandering-mean error (`harness.time_mean.wandering_mean_error`) to the blocking
    error (`harness.time_mean.blocking`) of the window's slab series (``slab_series.npz``: per
    snapshot, 1 d slabs; the core = `harness.dem.regions.core_mask` of the mean ν). The CG standard errors come from the same blocking of the
    same snapshots, so this factor carries the correction over to them. {} without a series."""
    from harness.dem.regions import Z_B, core_mask, free_surface
    from harness.time_mean import blocking, wandering_mean_error

    f = Path(entry_dir) / "slab_series.npz"
    if not f.exists():
        return {}
    d = np.load(f)
    z = d["z"]
    core = core_mask(z, free_surface(z, d["nu"].mean(axis=0)))
    out: dict[str, float] = {}
    series = {"nu_core": d["nu"][:, core].mean(axis=1), "u_core": d["u"][:, core].mean(axis=1),
              "T_core": d["T"][:, core].mean(axis=1), "u_b": d["u"][:, int(np.argmin(np.abs(z - Z_B)))]}
    for name, x in series.items():
        x = np.asarray(x, float)
        if len(x) < 16 or not np.isfinite(x).all():
            continue
        b = float(blocking(x).se)
        out[name] = float(wandering_mean_error(x).se) / b if b > 0 else float("nan")
    return out


def with_wandering_errors(rows: list[dict[str, Any]], fa: dict[str, float], fb: dict[str, float],
                          a: str = "main", b: str = "repeat") -> list[dict[str, Any]]:
    """Agreement rows with each side's s.e. scaled by its `se_factors` (1 where none): columns
    ``se_factor_<a>``, ``se_factor_<b>``, ``z_wandering`` and ``agree_wandering`` (|z| ≤ 3)."""
    out = []
    for r in rows:
        ka, kb = fa.get(r["quantity"], 1.0), fb.get(r["quantity"], 1.0)
        sig = math.hypot(r[f"{a}_se"] * ka, r[f"{b}_se"] * kb)
        z = r["difference"] / sig if sig > 0 else float("nan")
        out.append({**r, f"se_factor_{a}": ka, f"se_factor_{b}": kb, "z_wandering": z,
                    "agree_wandering": bool(abs(z) <= 3.0) if math.isfinite(z) else None})
    return out


def window_spread(windows: dict[tuple[str, str, str], dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (level, engine, scenario) with several windows of one flow ({key: w = 1 profile}) and per
    quantity: the windows' values' mean and standard deviation ``sd_between`` against the rms of
    their quoted s.e. (``se_rms``): ``ratio`` = sd_between / se_rms is ~1 when the s.e. describe the
    window-to-window scatter (with 2–3 windows the sd itself is uncertain by a factor ~2)."""
    from harness.dem import agreement

    out = []
    for (fid, eng, sid), frames in sorted(windows.items()):
        qs = [agreement.profile_quantities(f) for f in frames.values()]
        for name in qs[0]:
            v = np.array([q[name][0] for q in qs], float)
            se = np.array([q[name][1] for q in qs], float)
            sd, rms = float(np.std(v, ddof=1)), float(np.sqrt(np.mean(se**2)))
            out.append({"level": fid, "engine": eng, "scenario": sid, "quantity": name, "n_windows": len(v),
                        "mean": float(v.mean()), "sd_between": sd, "se_rms": rms,
                        "ratio": sd / rms if rms > 0 else float("nan")})
    return out


def provisional_engine_agreement(results_root=None) -> dict[str, Any]:
    """`engine_agreement` rows of each run still averaging in the resume bundle against the
    committed entry of the other engine at the same level and scenario, from the partial averages
    the run keeps so far (`dataset.partial_profiles`: the same regions and estimators as a
    finished entry, over fewer snapshots). A run averaging has passed its steady-state test, so the
    pair is steady if the committed entry is. {"rows": each row adds ``level``, ``scenario``, the
    running ``engine_in_progress`` with the ``n_snapshots``, ``t_first``, ``t_last`` its partial
    averages hold and their ``cg_code`` (``cg_current``: today's CG code); "profiles":
    {(level, scenario, engine in progress): {engine: w = 1 profile}}}."""
    from harness.dem import agreement

    from . import dataset

    root = dataset.RESULTS_DIR if results_root is None else results_root
    today = dataset.cg_code()
    rows: list[dict[str, Any]] = []
    profiles: dict[tuple[str, str, str], dict[str, Any]] = {}
    for eng, sid, fid, run, st in dataset.bundled_runs(root):
        other = "yade" if eng == "lammps" else "lammps"
        e = dataset.load_entry(root, fid, other, sid)
        if e is None or "w1" not in e.profiles:
            continue
        prof = dataset.partial_profiles(run, st)
        if prof is None:
            continue
        frames = {eng: prof["w1"], other: e.profiles["w1"]}
        a = prof["w1"].attrs
        extra = {"level": fid, "scenario": sid, "engine_in_progress": eng, "n_snapshots": int(a.get("n_snapshots", 0)),
                 "t_first": a.get("t_first"), "t_last": a.get("t_last"), "cg_code": a.get("cg_code"),
                 "cg_current": a.get("cg_code") == today}
        steady = e.status.get("status") == "ok"
        rows += [{**extra, **r, "steady": steady} for r in agreement.agreement_table(frames)]
        profiles[(fid, sid, eng)] = dict(sorted(frames.items()))
    return {"rows": rows, "profiles": profiles}


#: Block length ((d/g)^½) of the kinetic-energy block means whose spread measures oscillation.
OSCILLATION_BLOCK = 10.0


def energy_oscillation(energy, t_from: float, block: float = OSCILLATION_BLOCK) -> dict[str, Any] | None:
    """Spread of a run's kinetic energy and flow height over ``block``-long block means from
    ``t_from`` on: coefficient of variation (std/mean) of the block means about their linear
    trend (a steadily accelerating flow is a drift, not an oscillation; the trend's relative
    change over the window is ``ke_trend``), and the max/min ratio of the KE block means. Only
    whole blocks count. A steady flow's block means scatter by its noise only; intermittent
    oscillations of a confined flow (the paper's sidewall runs at 24° for e_n ≥ 0.6) scatter more."""
    if energy is None or len(energy) == 0:
        return None
    t = energy["t"].to_numpy(float)
    sel = t >= t_from
    if sel.sum() < 4:
        return None
    ts = t[sel]
    n = int(np.floor((ts[-1] - ts[0]) / block + 1e-9))
    if n < 4:
        return None
    idx = np.floor((ts - ts[0]) / block).astype(int)
    out: dict[str, Any] = {"t_from": float(t_from), "block": block, "n_blocks": n}
    centres = ts[0] + block * (np.arange(n) + 0.5)
    for col, key in (("KE", "ke"), ("h", "h")):
        v = energy[col].to_numpy(float)[sel]
        means = np.array([v[idx == k].mean() for k in range(n)])
        fit = np.polyval(np.polyfit(centres, means, 1), centres)
        out[f"{key}_cv"] = float(np.std(means - fit, ddof=2) / abs(np.mean(means)))
        if key == "ke":
            out["ke_trend"] = float((fit[-1] - fit[0]) / abs(np.mean(means)))
            out["ke_max_over_min"] = float(means.max() / means.min()) if means.min() > 0 else math.inf
    return out


def sidewall_runs(scenarios: list, results_root, engines, levels) -> list[dict[str, Any]]:
    """Every sidewall scene's committed DEM run at its best level (``levels`` in order of
    preference; smoke is no physics): status, energy oscillation over the averaging window (or
    the flow after tilting when the run was never averaged), and μ_w (`wall_fit`) where the run
    has profiles. Each record names the level and engine it comes from."""
    from . import dataset

    out = []
    for sc in scenarios:
        if not sc.sidewalls:
            continue
        for lev in (lv for lv in levels if lv != "smoke"):
            e = next((x for x in (dataset.entry_of(results_root, lev, eng, sc)[0] for eng in engines)
                      if x is not None), None)
            if e is None:
                continue
            st, prov = e.status, e.provenance
            t_end = float(prov.get("t_end") or 0.0)
            t_from = t_end - float(st["t_averaged"]) if st.get("t_averaged") else float(prov.get("t_tilt") or 0.0)
            rec = {"scenario": sc.id, "en": sc.en, "theta": sc.theta, "level": lev, "engine": e.engine,
                   "status": st.get("status"), "oscillation": energy_oscillation(e.energy, t_from)}
            fit = wall_fit(sc, {"profile": e.profiles["w1"]}) if "w1" in e.profiles else None
            out.append({**(fit or {}), **rec})
            break
    return out


def wall_fit(sc, dem: dict[str, Any]) -> dict[str, Any] | None:
    """μ_w from the spanwise-averaged core s/p of a sidewall run (eq. 51), with its s.e."""
    p = dem.get("profile")
    if p is None or "s" not in p or "p" not in p:
        return None
    z = p["z"].to_numpy()
    h = compare.free_surface(z, p["nu"].to_numpy())
    core = compare.region_masks(z, 1.5, h)["core"]
    l_y = float(getattr(sc, "ly", 66.0))

    def fit(normal: str) -> tuple[np.ndarray, float, float]:
        """s / (column ``normal``) in the core and its eq. 51 fit (μ_w, s.e.), weighted by 1/s.e.²."""
        ratio = (p["s"] / p[normal]).to_numpy()
        w = None if "s_se" not in p else 1.0 / np.maximum((p["s_se"] / p[normal]).to_numpy(), 1e-6) ** 2
        return ratio[core], *compare.fit_wall_friction(z[core], ratio[core], sc.theta, h, l_y,
                                                       None if w is None else w[core])

    ratio, mu, se = fit("p")
    out = {"scenario": sc.id, "en": sc.en, "theta": sc.theta, "mu_w": mu, "mu_w_se": se, "h": h,
           "z": z[core].tolist(), "s_over_p": ratio.tolist(), "l_y": l_y}
    if "szz" in p:
        # Eq. 51 comes from the momentum balances (eqs. 18-19) with isotropic normal stresses; the
        # normal stress they balance is sigma_zz (= rho g cos(theta) x the hold-up above z), and DEM's
        # sigma_zz / p is ~ 1.04-1.06 in the core, which shifts s/p off the fixed intercept tan(theta).
        # The same fit on s / sigma_zz is reported beside the printed one.
        rz, out["mu_w_szz"], out["mu_w_szz_se"] = fit("szz")
        out["szz_over_p"] = float(np.nanmean((p["szz"] / p["p"]).to_numpy()[core]))
        out["s_over_szz"] = rz.tolist()
    return out


def _not_run(what: str) -> dict[str, Any]:
    return {"status": "not_run", "message": f"not yet computed: {what}"}


def energy_budget(sc, dem: dict[str, Any]) -> dict[str, Any]:
    """The DEM energy budget of one steady profile: `harness.energy_budget`."""
    from harness.energy_budget import energy_budget as budget

    p = dem.get("profile")
    if p is None:
        return _not_run("no DEM profile")
    if "Gamma" not in p or "prod" not in p:
        return _not_run("the DEM profiles have no dissipation-rate column Gamma (re-export with the current CG)")
    r = {k: v for k, v in budget(p).items() if not isinstance(v, (list, dict, np.ndarray))}
    return {"status": "ok", **r}


def constitutive(sc, dem: dict[str, Any]) -> dict[str, Any]:
    """EKT's constitutive laws point by point against one steady DEM profile
    (`harness.constitutive_tests`): the per-point ratios at w = 1 d (eq. 17) and 0.1 d, and their
    per-region summaries."""
    from harness import constitutive_tests as ct

    profs = dem.get("profiles") or {}
    if "w1" not in profs:
        return _not_run("no DEM profile")
    out: dict[str, Any] = {"status": "ok", "en": sc.en, "theta": sc.theta}
    for name, w in (("w1", 1.0), ("w01", 0.1)):
        if name in profs and "Gamma" in profs[name]:
            pts = ct.pointwise(profs[name], sc.en, sc.mu, w=w)
            out[f"points_{name}"] = pts
            out[f"summary_{name}"] = ct.summarize(pts, w)
    if "summary_w1" not in out:
        return _not_run("the DEM profiles have no dissipation-rate column Gamma (re-export with the current CG)")
    return out


def top_layer(sc, dem: dict[str, Any]) -> dict[str, Any]:
    """Top-of-layer values at the candidate placements against eqs. 36–38:
    ``rows`` for the report (`harness.top_layer.top_table`), the width ``ladder``, and ``measured``
    (the ``pressure`` placement in the sharp-interface sense, `harness.top_layer.sharp_top`, with
    its basis and errors; ``measured_cg_w1``: the w = 1 d values) for the continuum routes'
    measured top."""
    from harness import top_layer as tl

    p = dem.get("profile")
    if p is None:
        return _not_run("no DEM profile")
    nu_core = dem.get("nu_core")
    if nu_core is None or not math.isfinite(nu_core) or "Txx" not in p:
        return _not_run("the DEM profiles have no core ν or no T components (re-export with the current CG)")
    out: dict[str, Any] = {"status": "ok", "rows": tl.top_table(p, sc.theta, nu_core)}
    out["ladder"] = tl.width_ladder(dem.get("profiles") or {"w1": p}, sc.theta, nu_core, bool(sc.sidewalls))
    try:
        sharp = tl.sharp_top(dem.get("profiles") or {"w1": p}, sc.theta, nu_core)
        out["measured"] = sharp["measured"]
        out["measured_basis"], out["measured_w"] = sharp["basis"], sharp["w"]
        out["measured_se"], out["measured_sys"] = sharp["se"], sharp["sys"]
        # the w = 1 d values the measured closure used before, kept beside
        out["measured_cg_w1"] = tl.measured_top(p, sc.theta, nu_core)
    except ValueError as exc:
        out["measured_message"] = str(exc)
    return out


def base_values(dem: dict[str, Any]) -> dict[str, Any] | None:
    """u_b and Q_b for the measured-base continuum variant: the sharp-interface values
    (`harness.boundary_values`: the base contacts' drag-weighted slip velocity and fluctuation
    power) where the entry has them, else the w = 1 profile at z = 1.5 d, with ``basis`` saying
    which. ``u_b_cg_w1``, ``Q_b_cg_w1``: the w = 1 values, kept beside."""
    def ok(v):
        return v is not None and math.isfinite(v)

    cg = {"u_b_cg_w1": dem.get("u_b"), "Q_b_cg_w1": dem.get("Q_b")}
    plane = dem.get("base_plane") or {}
    if ok(plane.get("gap_effective")):  # the base plane with its trapped spheres (`harness.dem.base_plane`)
        cg["edge_gap_effective"] = float(plane["gap_effective"])
    if ok(dem.get("u_b_sharp")) and ok(dem.get("Q_b_sharp")):
        return {"u_b": float(dem["u_b_sharp"]), "Q_b": float(dem["Q_b_sharp"]), "basis": "sharp interface", **cg}
    u_b, Q_b = dem.get("u_b"), dem.get("Q_b")
    if not (ok(u_b) and ok(Q_b)):
        return None
    return {"u_b": float(u_b), "Q_b": float(Q_b), "basis": "CG at w = 1 d, z = 1.5 d (no base-contact powers in "
            "this entry)", **cg}
