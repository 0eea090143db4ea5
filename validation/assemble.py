"""Turn the pipeline's results into figures, tables and ``report/index.html``."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from harness import layout

import numpy as np

from harness import __version__

from continuum.fileio import git_revision

from . import claims, figures, report
from . import sections as extra


def _git_commit() -> str:
    return git_revision(Path(__file__).parent) or "unknown"


def _status_rows(results: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for sid, e in results["scenarios"].items():
        d = e.get("dem") or {}
        row = {"scenario": sid, "effects": ", ".join(e["scenario"].get("effects", [])),
               "DEM": d.get("status"), "DEM source": d.get("source"), "DEM wall s": d.get("wall_s"),
               "DEM u_b (CG w=1 d at z_b)": d.get("u_b"), "DEM Q_b (CG w=1 d at z_b)": d.get("Q_b"),
               "DEM u_b (sharp)": d.get("u_b_sharp"), "DEM Q_b (sharp)": d.get("Q_b_sharp"),
               "DEM nu core (CG w=1 d)": d.get("nu_core")}
        for r, v in e.get("routes", {}).items():
            row[r] = v.get("status")
            ok = v.get("status") == "ok"  # a route without a steady state has no profile numbers
            row[f"{r} h"] = v.get("h") if ok else None
            row[f"{r} u_b"] = v.get("u_b") if ok else None
        rows.append(row)
    return rows


def _at_a_glance(ctab: list[dict[str, Any]], claims_anchor: str) -> str:
    """The report's first screen: one line per claim, its verdict and why, linked to the table."""
    items = []
    for r in ctab:
        why = r.get("why", "")
        why = why if len(why) <= 160 else why[:157] + "…"
        items.append(f"<li><b>{html.escape(r['id'])}</b> <span class='v-{html.escape(r['verdict'].replace(' ', '-'))}'>"
                     f"{html.escape(r['verdict'])}</span> — {html.escape(r['claim'][:140])} <small>({html.escape(why)})"
                     f"</small></li>")
    return (f"<p>Each of the paper's claims, judged on its nine scenes at paper level (details and the evidence: "
            f"<a href='#{claims_anchor}'>the claims table</a>).</p><ul class='glance'>" + "".join(items) + "</ul>")


#: The headline figure's scenes (the paper's Fig. 6: e_n = 0.5 at the three angles) and routes,
#: in order of preference: the printed EKT, then the variants that reach steady states.
HEADLINE_SCENES = ("en0.5-th24", "en0.5-th26", "en0.5-th28")
HEADLINE_ROUTES = ("bvp", "fipy", "bvp (full_pressure top)", "bvp (DEM top+base)", "algebraic")


def _headline(results: dict[str, Any], fig_dir: Path, out_dir: Path) -> str:
    """The paper's Fig. 6 on this sweep's data: DEM against every EKT route of `HEADLINE_ROUTES`
    that reached a steady state, for `HEADLINE_SCENES`; "" when none of them has DEM data."""
    panels = []
    for sid in HEADLINE_SCENES:
        e = results["scenarios"].get(sid) or {}
        prof = (e.get("dem") or {}).get("profile")
        if prof is None:
            continue
        every = {**(e.get("routes") or {}), **(e.get("dem_bc_routes") or {})}
        routes = {r: every[r]["profile"] for r in HEADLINE_ROUTES
                  if r in every and every[r].get("status") == "ok" and every[r].get("profile") is not None}
        missing = [r for r in HEADLINE_ROUTES if r in every and r not in routes]
        title = f"{sid}" + (f" (no steady state: {', '.join(missing)})" if missing else "")
        panels.append((title, {k: np.asarray(prof[k]) for k in prof.columns}, routes))
    if not panels:
        return ""
    png = fig_dir / "headline_fig6.png"
    figures.plot_headline(png, panels)
    return report.figure_html(png, "The paper's Fig. 6 here: e_n = 0.5 at 24°, 26°, 28° (paper level, LAMMPS), DEM "
                              "(symbols, ±1 s.e.) against each EKT route that reaches a steady state; a row's "
                              "title names the routes that do not.", out_dir)


def _this_run(results: dict[str, Any], fig_dir: Path, out_dir: Path) -> str | None:
    """When the sweep named scenes: each one's key numbers (DEM against every route) first."""
    ids = results.get("selected") or []
    if not ids:
        return None
    parts = []
    for sid in ids:
        e = results["scenarios"].get(sid) or (results.get("variant_scenes") or {}).get(sid)
        if e is None:
            continue
        d = e.get("dem") or {}
        rows = [{"route": "DEM", "status": d.get("status"), "h": d.get("h"), "nu core": d.get("nu_core"),
                 "u core": d.get("u_core"), "T core": d.get("T_core"), "u_b (sharp)": d.get("u_b_sharp"),
                 "u_b (CG w=1 d)": d.get("u_b")}]
        for name, v in {**(e.get("routes") or {}), **(e.get("dem_bc_routes") or {})}.items():
            ok = v.get("status") == "ok"
            rows.append({"route": name, "status": v.get("status"), **({"h": v.get("h"), "u_b": v.get("u_b")} if ok else {})})
        png = fig_dir / f"profiles_{sid}.png"
        fig = report.figure_html(png, f"{sid}: ν, T, u against z.", out_dir) if png.exists() else ""
        parts.append(f"<h3>{html.escape(sid)}</h3>" + report.table_html(rows, list(dict.fromkeys(
            k for r in rows for k in r))) + fig)
    return "".join(parts) if parts else None


def _error_rows(results: dict[str, Any], scenes: dict[str, dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Model − DEM error norms per scene, route, region and field (``scenes``: default the paper's)."""
    rows = []
    for sid, e in (results["scenarios"] if scenes is None else scenes).items():
        for route, regs in (e.get("errors") or {}).items():
            for reg, fields in regs.items():
                for f, v in fields.items():
                    rows.append({"scenario": sid, "route": route, "region": reg, "field": f, "rms": v["rms"],
                                 "rel_rms": v["rel_rms"], "mean (model−DEM)": v["mean"], "coverage": v["coverage"]})
    return rows


#: DEM numbers set side by side for a variant and its parent scene (`validation.stage_dem.dem_numbers`).
VARIANT_DEM_FIELDS = ("status", "h", "nu_core", "u_core", "T_core", "u_b", "Q_b")


def _variant_section(results: dict[str, Any], fig_dir: Path, out_dir: Path) -> tuple[str, str]:
    """Named scene variants (validation/scenarios/variants/) against the continuum routes, each
    beside its parent scene: DEM numbers, error norms of every route, and the profile figure."""
    title = "Scene variants against the continuum routes"
    variants = {k: v for k, v in (results.get("variant_scenes") or {}).items() if v.get("scenario")}
    walls = _variant_wall_rows(results)
    report.write_table(out_dir, "variant_sidewalls", walls)
    walls_html = ("<h3>Sidewall scene variants (best committed level)</h3><p>status, μ_w from the core s/p "
                  "(eq. 51, intercept tan θ, as printed) where the run has profiles; <code>mu_w_szz</code>: the "
                  "same fit on s/σ<sub>zz</sub>, the normal stress the momentum balances (eqs. 18–19) carry, which "
                  "eq. 51 equates with p by assuming isotropy (DEM's σ<sub>zz</sub>/p, <code>szz_over_p</code>, is "
                  "above 1, so s/p sits above tan θ even without walls); s.e. counting the profile's correlation "
                  "along z; and the spread of 10 (d/g)<sup>½</sup> block means of KE "
                  "and h (named in the evidence of claims 5 and 6b, not counted: the claims use the paper scenes "
                  "only).</p>" + report.table_html(walls, list(walls[0].keys()), "status")) if walls else ""
    vfits = [r for r in results.get("variant_sidewall_runs") or [] if "s_over_p" in r]
    if vfits:
        png = fig_dir / "stress_ratio_wall_variants.png"
        _stress_ratio_figure(png, vfits + [dict(f, scenario=f"{f['scenario']} (s/σ_zz)", s_over_p=f["s_over_szz"],
                                                mu_w=f["mu_w_szz"]) for f in vfits if "s_over_szz" in f])
        walls_html += report.figure_html(png, "Sidewall scene variants: spanwise-averaged core stress ratio with "
                                         "the fitted eq. 51 (each run's own l_y): s/p as printed, and s/σ_zz "
                                         "(labelled) with μ_w fitted to it.", out_dir)
    if not variants:
        report.write_table(out_dir, "variant_dem", [])
        report.write_table(out_dir, "variant_errors", [])
        return title, ("<p class='missing'><em>Not yet computed: no scenario variant (validation/scenarios/variants/) "
                       "with committed DEM data at this level.</em></p>" + walls_html)
    dem_rows, err_rows, figs = [], [], []
    for vid, v in variants.items():
        parent = results["scenarios"].get(v["parent"]) or {}
        for name, e in ((vid, v), (v["parent"], parent)):
            d = e.get("dem") or {}
            dem_rows.append({"variant": vid, "scene": name, "engine": next(iter(e.get("dem_engines") or {}), None),
                             **{f: d.get(f) for f in VARIANT_DEM_FIELDS}})
        mine = {(r["route"], r["region"], r["field"]): r for r in _error_rows(results, {vid: v})}
        theirs = {(r["route"], r["region"], r["field"]): r for r in _error_rows(results, {v["parent"]: parent})}
        for k in sorted(set(mine) | set(theirs)):
            if k[1] == "top":
                continue
            err_rows.append({"variant": vid, "parent": v["parent"], "route": k[0], "region": k[1], "field": k[2],
                             "rel_rms (variant DEM)": (mine.get(k) or {}).get("rel_rms"),
                             "rel_rms (parent DEM)": (theirs.get(k) or {}).get("rel_rms")})
        figs.append(_profile_figure(vid, v, results, fig_dir, out_dir))
    report.write_table(out_dir, "variant_dem", dem_rows)
    report.write_table(out_dir, "variant_errors", err_rows)
    desc = "".join(f"<li><b>{html.escape(k)}</b> (of {html.escape(v['parent'])}): {html.escape(v.get('description', ''))}</li>"
                   for k, v in variants.items())
    return title, ("<p>Variants answer a side question and never stand in for a paper scene (the claims use the "
                   "paper scenes only). Each variant's DEM is compared with the continuum routes of its own "
                   "model, next to the parent scene's DEM against the parent's routes. The continuum models "
                   "take the base geometry from the scenario's <code>edge_gap</code> (Richman's ξ), not from "
                   "its number of glued spheres.</p><ul>" + desc + "</ul>"
                   + report.table_html(dem_rows, ["variant", "scene", "engine", *VARIANT_DEM_FIELDS], "status")
                   + report.table_html(err_rows, list(err_rows[0].keys()) if err_rows else ["variant"])
                   + "".join(figs) + walls_html)


def _stress_ratio_figure(png: Path, fits: list[dict[str, Any]]) -> None:
    """Paper Fig. 9: the core s/p of each fitted sidewall run with its eq. 51 line."""
    figures.plot_stress_ratio(png, [dict(label=f["scenario"], z=f["z"], s_over_p=f["s_over_p"], theta_deg=f["theta"],
                                         h=f["h"], l_y=f["l_y"], mu_w=f["mu_w"]) for f in fits])


#: The eq. 51 fit's columns of a sidewall run's row (`validation.stage_compare.wall_fit`).
WALL_FIT_FIELDS = ("mu_w", "mu_w_se", "mu_w_szz", "mu_w_szz_se", "szz_over_p")


def _variant_wall_rows(results: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per sidewall scene variant's committed run (`validation.stage_compare.sidewall_runs`)."""
    return [{**{k: r.get(k) for k in ("scenario", "en", "theta", "level", "engine", "status", *WALL_FIT_FIELDS)},
             "KE block CV": (r.get("oscillation") or {}).get("ke_cv"),
             "h block CV": (r.get("oscillation") or {}).get("h_cv")}
            for r in results.get("variant_sidewall_runs") or []]


def _messages(results: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for sid, e in results["scenarios"].items():
        for stage, v in [("DEM", e.get("dem") or {})] + list(e.get("routes", {}).items()):
            if v.get("status") not in ("ok", None):
                rows.append({"scenario": sid, "stage": stage, "status": v.get("status"), "message": v.get("message")})
    return rows


RESULTS_DIR = layout.RESULTS_DIR


def _committed_maps() -> str:
    """Tables of ``validation/results/bvp_existence_map.csv`` and ``fipy_verdicts.csv`` (if present)."""
    import pandas as pd

    out = []
    bvp = RESULTS_DIR / "bvp_existence_map.csv"
    if bvp.exists():
        df = pd.read_csv(bvp)
        d = df[df["variant"] == "default"].copy()
        d["cell"] = [("ok" if st == "ok" else f"{st} (σ_end {be:.2f})" if pd.notna(be) else st)
                     for st, be in zip(d["status"], d["branch_end"])]
        for walls, g in d.groupby("sidewalls"):
            piv = g.pivot_table(index="en", columns="theta", values="cell", aggfunc="first")
            rows = [{"e_n": en, **{f"{int(t)}°": piv.loc[en, t] for t in piv.columns}} for en in piv.index]
            out.append(f"<h3>BVP, printed model, {'with' if walls else 'without'} sidewalls</h3><p>σ_end: the smallest "
                       "factor on the top shear stress s_t (eq. 37) for which a steady solution exists; 1 would be the "
                       f"printed model. Source: {html.escape(bvp.name)} (validation/bvp_existence.py).</p>"
                       + report.table_html(rows, list(rows[0].keys())))
        var = df[df["variant"] != "default"]
        if len(var):
            cols = [c for c in ("variant", "en", "theta", "sidewalls", "status", "h", "nu_b", "u_b", "branch_end",
                                "reason", "theta_max") if c in var.columns]
            out.append("<h3>BVP variants</h3>" + report.table_html(var[cols].to_dict("records"), cols, "status"))
    fv = RESULTS_DIR / "fipy_verdicts.csv"
    if fv.exists():
        df = pd.read_csv(fv)
        cols = [c for c in df.columns if c in ("top_pressure", "en", "theta_deg", "status", "verdict", "h", "mean_u",
                                               "acceleration", "nu_t", "T_t", "nu_t_T_t", "t_final", "cells", "reason")]
        out.append(f"<h3>FiPy relaxation verdicts</h3><p>Source: {html.escape(fv.name)} (validation/fipy_verdicts.py).</p>"
                   + report.table_html(df[cols].to_dict("records"), cols, "status"))
    return "".join(out)


def _profile_figure(sid: str, e: dict[str, Any], results: dict[str, Any], fig_dir: Path, out_dir: Path) -> str:
    """One scene's ν, T, u profiles: its DEM (every engine, and the variants of the scene) with
    every continuum route; the figure's HTML, or a "not yet computed" line when nothing is there."""
    dem = e.get("dem") or {}
    prof = dem.get("profile")
    dem_data = None if prof is None else {k: np.asarray(prof[k]) for k in prof.columns}
    route_profiles = {r: v.get("profile") for r, v in e.get("routes", {}).items()}
    route_profiles.update({r: v.get("profile") for r, v in (e.get("dem_bc_routes") or {}).items()
                           if v.get("profile") is not None})
    notes = {r: f"{v.get('status')}" for r, v in e.get("routes", {}).items() if v.get("profile") is None}
    if prof is None:
        notes["DEM"] = str(dem.get("status"))
    png = fig_dir / f"profiles_{sid}.png"
    engines = list((e.get("dem_engines") or {}).keys())
    others = {}
    for eng in engines[1:]:
        op = e["dem_engines"][eng].get("profile")
        if op is not None:
            others[f"DEM ({eng})"] = {k: np.asarray(op[k]) for k in op.columns}
    for vid, v in (results.get("dem_variants") or {}).items():  # scenario variants of this scene
        if v["parent"] == sid:
            others[f"DEM variant {vid} ({v['engine']})"] = {k: np.asarray(v["profile"][k]) for k in v["profile"].columns}
    if dem_data is None and not others and all(v is None for v in route_profiles.values()):
        why = "; ".join(f"{k}: {v}" for k, v in notes.items())
        png.unlink(missing_ok=True)
        png.with_suffix(".csv").unlink(missing_ok=True)
        return f"<p class='missing'><b>{html.escape(sid)}</b>: not yet computed ({html.escape(why)}).</p>"
    label = f"DEM ({engines[0]})" if engines else "DEM"
    figures.plot_profiles(png, f"{sid}: " + ", ".join(e["scenario"].get("effects", [])), dem_data, route_profiles,
                          notes=notes, dem_label=label, dem_others=others,
                          statuses={r: str(v.get("status")) for r, v in
                                    list(e.get("routes", {}).items()) + list((e.get("dem_bc_routes") or {}).items())})
    return report.figure_html(png, f"{sid}: ν, T, u against z.", out_dir)


def build(results: dict[str, Any], out_dir: Path) -> Path:
    """Write every figure (PNG + CSV), every table (JSON + CSV) and ``index.html`` under ``out_dir``."""
    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    sections: list[tuple[str, str]] = []

    # Claims first: it is what a referee reads; one line each on the first screen.
    ctab = claims.claims_table(results)
    report.write_table(out_dir, "claims", ctab)
    headline = _headline(results, fig_dir, out_dir)
    sections.append(("At a glance", _at_a_glance(ctab, "s1") + headline))
    sections.append(("The paper's claims", report.table_html(ctab, ["id", "claim", "verdict", "evidence", "why", "beyond"], "verdict")))

    st = _status_rows(results)
    report.write_table(out_dir, "status", st)
    cols = list(st[0].keys()) if st else []
    quiet = {"not_run", None}
    shown = [r for r in st if not ({r.get("DEM")} | {r.get(k) for k in results.get("routes", [])}) <= quiet]
    hidden = [r for r in st if r not in shown]
    sections.append(("Scenarios and route status", report.table_html(shown, cols) + (
        f"<details><summary>{len(hidden)} scenes with nothing computed in this sweep</summary>"
        + report.table_html(hidden, ["scenario", "effects"]) + "</details>" if hidden else "")))

    # Profiles per scenario (paper Figs. 6, 7, 10).
    body = [_profile_figure(sid, e, results, fig_dir, out_dir) for sid, e in results["scenarios"].items()]
    sections.append(("Profiles (paper Figs. 6, 7, 10)", "".join(body)))
    this = _this_run(results, fig_dir, out_dir)
    if this:  # the scenes this sweep was asked for, first
        sections.insert(0, ("This run", this))
        sections[1] = ("At a glance", _at_a_glance(ctab, "s2") + headline)

    errs = _error_rows(results)
    report.write_table(out_dir, "errors", errs)
    core = [r for r in errs if r["region"] == "core"]
    sections.append(("Error norms against DEM", "<p>RMS of model − DEM per region (base: z < 4.5 d; top: the 3 d below the DEM "
                     "free surface; core: between). All regions are in errors.csv.</p>" +
                     report.table_html(core, ["scenario", "route", "field", "rms", "rel_rms", "mean (model−DEM)", "coverage"])))

    sections.append(_variant_section(results, fig_dir, out_dir))
    sections.append(extra.engine_agreement(results, out_dir))
    sections.append(extra.engine_agreement_committed(results, out_dir))
    sections.append(extra.dem_data_set(results, out_dir))
    sections.append(extra.dem_boundaries(results, out_dir))
    sections.append(extra.base_handoff(results, out_dir))
    sections.append(extra.constitutive_laws(results, out_dir, fig_dir))
    sections.append(extra.calibrated_laws(results, out_dir))
    sections.append(extra.energy_budget(results, out_dir))
    sections.append(extra.top_layer(results, out_dir))

    agree = [{"scenario": s, **e["bvp_vs_fipy"]} for s, e in results["scenarios"].items() if e.get("bvp_vs_fipy")]
    report.write_table(out_dir, "bvp_vs_fipy", agree)
    sections.append(("BVP vs FiPy agreement (this sweep)", report.table_html(agree, ["scenario", "nu", "T", "u", "dh"])
                     if agree else "<p>No scenario where both continuum routes returned a profile.</p>"))
    sections.append(extra.bvp_vs_fipy_committed(out_dir))

    # Fig. 5: p/T vs ν at two CG widths.
    body = []
    for sid, e in results["scenarios"].items():
        profs = (e.get("dem") or {}).get("profiles") or {}
        if "w1" in profs and "w01" in profs and not e["scenario"]["sidewalls"]:
            png = fig_dir / f"pressure_ratio_{sid}.png"
            figures.plot_pressure_ratio(png, e["scenario"]["en"], {1.0: profs["w1"], 0.1: profs["w01"]})
            body.append(report.figure_html(png, f"{sid}: p/(ρ_p T) against ν at w = 1 d and 0.1 d, with f1 (eq. 21); "
                                           "filled symbols: base region z < 4.5 d.", out_dir))
    sections.append(("Pressure and temperature (paper Fig. 5)", "".join(body) or "<p>No DEM profiles.</p>"))

    # Fig. 9: s/p with sidewalls.
    fits = results.get("wall_fits", [])
    if fits:
        png = fig_dir / "stress_ratio_walls.png"
        _stress_ratio_figure(png, fits)
        wrows = [{**{k: f.get(k) for k in ("scenario", "en", "theta", *WALL_FIT_FIELDS, "level", "engine", "status")},
                  **{f"KE {k}": (f.get("oscillation") or {}).get(v) for k, v in
                     (("block CV", "ke_cv"), ("max/min", "ke_max_over_min"))},
                  "h block CV": (f.get("oscillation") or {}).get("h_cv")} for f in fits]
        report.write_table(out_dir, "wall_friction", wrows)
        sections.append(("Sidewalls: s/p and μ_w (paper Fig. 9, eq. 51)", report.figure_html(png, "Spanwise-averaged core s/p with "
                         "the fitted eq. 51.", out_dir)
                         + "<p>level/engine: the committed run each fit comes from (a sidewall scene without data at the "
                         "report's level uses its best committed level, named here). KE, h block CV: spread of 10 (d/g)^½ "
                         "block means over the averaging window (oscillation, claim 6b).</p>"
                         + report.table_html(wrows, list(wrows[0].keys()), "status")))
    else:
        sections.append(("Sidewalls: s/p and μ_w (paper Fig. 9, eq. 51)", "<p>No sidewall DEM run in this sweep.</p>"))

    # Fig. 8: measured base values.
    mb = results.get("measured_base") or {}
    r26 = mb.get("26")
    if r26:
        e = results["scenarios"].get("en0.7-th26", {})
        prof = (e.get("dem") or {}).get("profile")
        dem_data = None if prof is None else {k: np.asarray(prof[k]) for k in prof.columns}
        png = fig_dir / "measured_base_en0.7-th26.png"
        alg = (e.get("routes") or {}).get("algebraic", {}).get("profile")
        figures.plot_profiles(png, f"e_n = 0.7, θ = 26°, base u_b = {mb['u_b']}, Q_b = {mb['Q_b']} imposed (BVP: {r26.get('status')})",
                              dem_data, {"bvp_measured_base": r26.get("profile"), "algebraic": alg})
        txt = "; ".join(f"θ = {k}°: {html.escape(str(v.get('status')))} — {html.escape(str(v.get('message', ''))[:200])}"
                        for k, v in mb.items() if isinstance(v, dict))
        sections.append(("BVP with measured base values (paper Fig. 8)", report.figure_html(png, "BVP with the DEM-measured base "
                         "values of the paper.", out_dir) + f"<p>{txt}</p>"))

    # Existence map.
    ex = results.get("existence") or []
    if ex:
        dem_pts = [{"en": e["scenario"]["en"], "theta": e["scenario"]["theta"], "status": (e.get("dem") or {}).get("status")}
                   for e in results["scenarios"].values() if not e["scenario"]["sidewalls"]]
        png = fig_dir / "existence.png"
        figures.plot_existence(png, [{**r, "theta_lo": r.get("theta_lo", r.get("theta_min_tried"))} for r in ex], dem_pts)
        report.write_table(out_dir, "existence", ex)
        sections.append(("Existence map θ_max(e_n)", report.figure_html(png, "Largest inclination with a steady solution per "
                         "route, and the DEM's steady cases.", out_dir) + report.table_html(ex, ["route", "en", "theta_max", "limit", "wall_s"])))

    # The committed existence map of the BVP route and the FiPy verdicts (validation/results/).
    body = _committed_maps()
    if body:
        sections.append(("Existence, case by case (committed maps)", body))
    sections.append(extra.existence_committed(out_dir))
    sections.append(extra.bvp_states(out_dir))
    sections.append(extra.calibrated_existence(out_dir))

    # Accuracy vs cost.
    cost = results.get("cost") or []
    report.write_table(out_dir, "cost", cost)
    if cost:
        png = fig_dir / "accuracy_vs_cost.png"
        figures.plot_cost(png, cost)
        sections.append(("Accuracy against cost", report.figure_html(png, "Error against wall time, measured in this run.", out_dir)
                         + report.table_html(cost, ["route", "knob", "value", "wall_s", "particle_steps", "error",
                                                    "error_kind", "status", "case"])))
    else:
        sections.append(("Accuracy against cost", "<p>No cost measurements in this sweep.</p>"))
    sections.append(extra.dem_ladder(results, out_dir))
    sections.append(extra.harness_overhead(out_dir))
    sections.append(extra.mpi_scaling(out_dir))
    sections.append(extra.stability(out_dir))

    msgs = _messages(results)
    sections.append(("Failures and non-ok verdicts", report.table_html(msgs, ["scenario", "stage", "status", "message"]) if msgs
                     else "<p>None.</p>"))

    meta = {"code version": f"ekt-harness {__version__} ({_git_commit()})", "fidelity": results.get("fidelity"),
            "DEM engine": results.get("engine"), "routes": ", ".join(results.get("routes", [])),
            "DEM data": ", ".join(sorted({str((e.get("dem") or {}).get("source")) for e in results["scenarios"].values()
                                          if (e.get("dem") or {}).get("source")})) or "none",
            "wall time of this run (s)": results.get("wall_s")}
    index = report.render(out_dir, sections, meta)
    summary = {"report": str(index), "wall_s": results.get("wall_s"), "claims": [{k: r[k] for k in ("id", "verdict")} for r in ctab],
               "scenarios": {s: {"dem": (e.get("dem") or {}).get("status"),
                                 **{r: v.get("status") for r, v in e.get("routes", {}).items()}}
                             for s, e in results["scenarios"].items()}}
    report.write_unless_only_stamps_changed(out_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    return index
