"""The paper's claims (``ekt_equations.md``, "What the paper reports"), each confronted with our
evidence and given a verdict: "reproduced", "not reproduced" or "not tested" (with why).

Each ``claim_*`` function takes the pipeline's results (plain dicts, see `validation.pipeline`)
and returns a row ``{"id", "claim", "evidence", "verdict", "why"}``. The tolerances used for a
verdict are stated in the row's ``why`` so a reader can disagree with them.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any, Callable, Mapping

from harness import layout

import numpy as np

from continuum import constitutive as c

from . import compare

VERDICTS = ("reproduced", "not reproduced", "not tested")
Results = Mapping[str, Any]


def _row(cid: str, claim: str, evidence: str, verdict: str, why: str) -> dict[str, str]:
    assert verdict in VERDICTS
    return {"id": cid, "claim": claim, "evidence": evidence, "verdict": verdict, "why": why}


def _periodic(results: Results, en: float, theta: float) -> Mapping[str, Any] | None:
    for s in results.get("scenarios", {}).values():
        sc = s["scenario"]
        if not sc["sidewalls"] and abs(sc["en"] - en) < 1e-9 and abs(sc["theta"] - theta) < 1e-9:
            return s
    return None


#: Statuses that are a verdict of a route; "not_run" and "failed" (a crash) are not evidence.
VERDICT_STATUSES = ("ok", "no_steady_state", "diverged")
#: DEM fidelity levels whose flows are not meant to be steady (pipeline checks only).
PIPELINE_LEVELS = ("smoke",)


def _route_status(results: Results, route: str, en: float, theta: float) -> str | None:
    s = _periodic(results, en, theta)
    if s is None or route not in s.get("routes", {}):
        return None
    st = s["routes"][route].get("status")
    return st if st in VERDICT_STATUSES else None


def _pipeline_level(results: Results) -> bool:
    return results.get("fidelity") in PIPELINE_LEVELS


def _pipeline_row(cid: str, claim: str, results: Results) -> dict[str, str]:
    """A DEM claim at a pipeline-check level: not evidence either way."""
    return _row(cid, claim, f"DEM at the {results.get('fidelity')} level only", "not tested",
                "the smoke level is a pipeline check (small tile, soft contacts, flow not yet steady); "
                "run `harness validate --fidelity quick` or higher")


def claim_existence_full(results: Results) -> dict[str, str]:
    claim = ("Full EKT has steady solutions for e_n = 0.5 at 24°, 26°, 28°, but for e_n = 0.7 only up "
             "to slightly above 24°.")
    st = {(en, th): _route_status(results, "bvp", en, th) for en in (0.5, 0.7) for th in (24, 26, 28)}
    tm = {r["en"]: r.get("theta_max") for r in results.get("existence", []) if r.get("route") == "bvp"}
    if any(v is None for v in st.values()):
        return _row("1a", claim, "BVP not run on every paper case", "not tested", "missing BVP results")
    ev = "; ".join(f"e_n={en}, θ={th}°: {v}" for (en, th), v in st.items())
    if tm:
        ev += "; θ_max(BVP): " + ", ".join(f"e_n={k}: {('%.1f°' % v) if v is not None else 'none found'}" for k, v in sorted(tm.items()))
    paper = {(0.5, 24): "ok", (0.5, 26): "ok", (0.5, 28): "ok", (0.7, 24): "ok", (0.7, 26): "no_steady_state",
             (0.7, 28): "no_steady_state"}
    same = all(st[k] == v for k, v in paper.items())
    return _row("1a", claim, ev, "reproduced" if same else "not reproduced",
                "the verdict compares the BVP status at the six paper cases with the paper's map "
                "(ok at all e_n = 0.5 angles and e_n = 0.7 at 24°; none at 26°, 28° for e_n = 0.7)")


def claim_existence_algebraic(results: Results) -> dict[str, str]:
    claim = "The algebraic approximation has solutions at all three angles."
    st = {(en, th): _route_status(results, "algebraic", en, th) for en in (0.5, 0.6, 0.7) for th in (24, 26, 28)}
    known = {k: v for k, v in st.items() if v is not None}
    if not known:
        return _row("1b", claim, "algebraic route not run", "not tested", "missing results")
    ev = ", ".join(f"({en}, {th}°): {v}" for (en, th), v in sorted(known.items()))
    ok = all(v == "ok" for v in known.values())
    return _row("1b", claim, ev, "reproduced" if ok else "not reproduced",
                f"{len(known)} of 9 paper cases without sidewalls solved by eq. 45 and eqs. 46–50")


def claim_measured_base(results: Results) -> dict[str, str]:
    claim = ("With the DEM-measured base values (e_n = 0.7, θ = 26°) a solution exists, but ν increases "
             "toward the base, unlike DEM; no solution above 26° even then.")
    mb = results.get("measured_base")
    if not mb:
        return _row("2", claim, "measured-base BVP not run", "not tested", "missing results")
    r26, r28 = mb.get("26"), mb.get("28")
    if r26 is None:
        return _row("2", claim, "measured-base BVP at 26° missing", "not tested", "missing results")
    ev = f"BVP with u_b = {mb.get('u_b')}, Q_b = {mb.get('Q_b')} at 26°: {r26['status']}"
    verdict = "not reproduced"
    if r26["status"] == "ok":
        nu = np.asarray(r26["profile"]["nu"], float)
        z = np.asarray(r26["profile"]["z"], float)
        core = compare.region_masks(z, z[0], z[-1])["core"]
        rising = nu[0] > np.median(nu[core]) if core.any() else False
        ev += f"; ν_b = {nu[0]:.3f} vs core {np.median(nu[core]):.3f} ({'increases' if rising else 'decreases'} toward the base)"
        if r28 is not None:
            ev += f"; at 28°: {r28['status']}"
        verdict = "reproduced" if rising and (r28 is None or r28["status"] != "ok") else "not reproduced"
    return _row("2", claim, ev, verdict, "ν increasing toward the base = ν_b above the core median; "
                "28° must have no solution for 'reproduced'")


def _dem_profiles(results: Results, sidewalls: bool = False):
    for sid, s in results.get("scenarios", {}).items():
        d = s.get("dem") or {}
        if d.get("profile") is not None and s["scenario"]["sidewalls"] == sidewalls:
            yield sid, s, d


def claim_dem_layers(results: Results) -> dict[str, str]:
    claim = ("DEM: ν drops in conductive layers near the base and the free surface; the dense core "
             "ν > 0.5 obeys p = f1 T; near the base (z < 3d) p/(ρ_p T) departs from f1.")
    if _pipeline_level(results):
        return _pipeline_row("3", claim, results)
    ev, checks, fig5 = [], [], None
    for sid, s, d in _dem_profiles(results):
        pr = d["profile"]
        z, nu, p, T = (np.asarray(pr[k], float) for k in ("z", "nu", "p", "T"))
        h = compare.free_surface(z, nu)
        m = compare.region_masks(z, 1.5, h)
        if not m["core"].any():
            continue
        nu_core = float(np.median(nu[m["core"]]))
        nu_base = float(np.median(nu[m["base"] & (z >= 1.5)])) if m["base"].any() else float("nan")
        dense = m["core"] & (nu > 0.5) & (T > 0) & (nu < c.NU_C)
        base = m["base"] & (nu > 0.3) & (T > 0) & (nu < c.NU_C)
        en = s["scenario"]["en"]
        dev_core = float(np.median(np.abs(p[dense] / (c.f1(nu[dense], en) * T[dense]) - 1))) if dense.any() else float("nan")
        dev_base = float(np.median(np.abs(p[base] / (c.f1(nu[base], en) * T[base]) - 1))) if base.any() else float("nan")
        ev.append(f"{sid}: ν core {nu_core:.3f}, base layer {nu_base:.3f}; |p/(f1T)−1| core {dev_core:.2f}, base {dev_base:.2f}")
        checks.append(nu_base < nu_core and dev_core < 0.15 and (not math.isfinite(dev_base) or dev_base > dev_core))
        if (en, s["scenario"]["theta"]) == (0.7, 26.0):
            fig5 = (checks[-1], dev_core)
    if not checks:
        return _row("3", claim, "no DEM profile", "not tested", "no DEM run produced a profile")
    fid = results.get("fidelity", "?")
    at_fig5 = "" if fig5 is None else (
        f"; the paper's Fig. 5 shows only e_n 0.7, 26°, where this run {'passes' if fig5[0] else 'fails'} "
        f"(core {fig5[1]:.2f})")
    return _row("3", claim, "; ".join(ev), "reproduced" if all(checks) else "not reproduced",
                f"per scenario: base-layer ν below core ν, |p/(f1 T) − 1| < 15 % in the dense core (CG and "
                f"statistical error of a {fid}-level run), and larger near the base; every scene with DEM "
                f"profiles must pass" + at_fig5)


def claim_scale_dependency(results: Results) -> dict[str, str]:
    claim = ("Coarse-graining with w = 1d leaves a scale dependency; w = 0.1d removes it for T; the "
             "correction σ^k′ = σ^k − ρ γ̇² w²/3 (eq. 17) was applied.")
    if _pipeline_level(results):
        return _pipeline_row("4", claim, results)
    ev, flags = [], []
    for sid, s, d in _dem_profiles(results):
        t1, t01, t1c = d.get("T_core_w1"), d.get("T_core_w01"), d.get("T_core_w1_corrected")
        if t1 is None or t01 is None:
            continue
        ev.append(f"{sid}: core T at w=1: {t1:.4f}, w=1 corrected: {t1c:.4f}, w=0.1: {t01:.4f}")
        flags.append(abs(t1 - t01) / t01 > 0.02 and abs(t1c - t01) < abs(t1 - t01))
    if not flags:
        return _row("4", claim, "CG width comparison not available", "not tested", "no DEM profile at both widths")
    return _row("4", claim, "; ".join(ev), "reproduced" if all(flags) else "not reproduced",
                "scale dependency = core T differs by > 2 % between w = 1 and 0.1; the eq. 17 correction must move "
                "the w = 1 value toward the w = 0.1 value")


def claim_wall_friction(results: Results) -> dict[str, str]:
    claim = ("Sidewalls: spanwise-averaged s/p is linear in z in the core, s/p = tan θ − (μ_w/l_y)(h−z), "
             "with μ_w ≈ 0.15 independent of e_n and θ.")
    if _pipeline_level(results):
        return _pipeline_row("5", claim, results)
    fits = results.get("wall_fits", [])
    # named side questions (another channel width or base): shown, never counted
    var = "; ".join(f"{r['scenario']} ({r.get('level')}, {r.get('engine')}, {r.get('status')})"
                    + (f": μ_w = {r['mu_w']:.3f} ± {r['mu_w_se']:.3f}" if "mu_w" in r else "")
                    + (f" (on s/σ_zz: {r['mu_w_szz']:.3f} ± {r['mu_w_szz_se']:.3f})" if "mu_w_szz" in r else "")
                    for r in results.get("variant_sidewall_runs") or [])
    var = f"; scene variants (not counted): {var}" if var else ""
    if not fits:
        runs = results.get("sidewall_runs") or []
        if runs:  # runs without profiles: every one stopped before averaging (e.g. crystallized)
            ev = "; ".join(f"{r['scenario']} ({r.get('level')}, {r.get('engine')}): {r.get('status')}" for r in runs)
            return _row("5", claim, ev + var, "not tested", "no sidewall run has profiles to fit μ_w on ('ordered' = "
                        "the flow crystallized into sliding layers and was not averaged)")
        return _row("5", claim, "no sidewall DEM run" + var, "not tested", "no DEM profile with sidewalls")
    ev = "; ".join(f"{f['scenario']}" + (f" ({f['level']}, {f['engine']})" if f.get("level") else "")
                   + f": μ_w = {f['mu_w']:.3f} ± {f['mu_w_se']:.3f}"
                   + (f" (on s/σ_zz: {f['mu_w_szz']:.3f} ± {f['mu_w_szz_se']:.3f})" if "mu_w_szz" in f else "")
                   for f in fits) + var
    mus = np.array([f["mu_w"] for f in fits], float)
    ses = np.array([f["mu_w_se"] for f in fits], float)
    near = bool(np.all(np.abs(mus - 0.15) <= np.maximum(2 * ses, 0.03)))
    const = wall_friction_constancy(mus, ses)
    ev += "; " + const["text"]
    szz = [f for f in fits if "mu_w_szz" in f]
    if len(szz) == len(fits):  # the same test on s/σ_zz, the normal stress eqs. 18-19 balance
        cz = wall_friction_constancy(np.array([f["mu_w_szz"] for f in szz], float),
                                     np.array([f["mu_w_szz_se"] for f in szz], float))
        ev += "; on s/σ_zz: " + cz["text"]
    ok = near and const["constant"] is not False
    return _row("5", claim, ev, "reproduced" if ok else "not reproduced",
                "each fitted μ_w (eq. 51 on s/p, intercept tan θ, as printed) within max(2 s.e., 0.03) of 0.15 "
                "(0.03 = the paper's visual fit precision), and, with two or more scenes, one constant μ_w "
                "for every e_n and θ (χ² of the weighted mean, p ≥ 0.01)")


def wall_friction_constancy(mus: np.ndarray, ses: np.ndarray) -> dict[str, Any]:
    """Whether fitted μ_w of several scenes are one constant within their standard errors.

    The weighted mean μ̄ = Σ μ_i/σ_i² / Σ 1/σ_i², χ² = Σ ((μ_i − μ̄)/σ_i)² on n − 1 degrees of
    freedom and its p-value; ``constant`` is None for fewer than two scenes.

    >>> r = wall_friction_constancy(np.array([0.15, 0.16]), np.array([0.01, 0.01]))
    >>> round(r["mean"], 3), round(r["chi2"], 2), r["constant"]
    (0.155, 0.5, True)
    >>> wall_friction_constancy(np.array([0.10, 0.20]), np.array([0.01, 0.01]))["constant"]
    False
    """
    from scipy.stats import chi2

    ok = np.isfinite(mus) & np.isfinite(ses) & (ses > 0)
    mus, ses = mus[ok], ses[ok]
    if mus.size < 2:
        return {"constant": None, "text": "constancy over e_n and θ not tested (fewer than two scenes with μ_w)"}
    wts = 1.0 / ses**2
    mean = float(np.sum(wts * mus) / np.sum(wts))
    c2 = float(np.sum(((mus - mean) / ses) ** 2))
    dof = int(mus.size - 1)
    pval = float(chi2.sf(c2, dof))
    const = pval >= 0.01
    return {"constant": const, "mean": mean, "mean_se": float(np.sqrt(1.0 / np.sum(wts))), "chi2": c2, "dof": dof,
            "p": pval, "text": (f"{mus.size} scenes: weighted mean {mean:.3f} ± {np.sqrt(1.0 / np.sum(wts)):.3f}, "
                                f"χ²/dof = {c2:.1f}/{dof} (p = {pval:.2g}): "
                                + ("one μ_w for every e_n and θ within errors" if const
                                   else "μ_w differs between scenes beyond its errors"))}


def claim_dem_range(results: Results) -> dict[str, str]:
    claim = ("DEM steady flows exist for roughly 21°–29° without sidewalls; intermittent oscillations of "
             "kinetic energy and height with sidewalls for e_n ≥ 0.6 at 24°.")
    if _pipeline_level(results):
        return _pipeline_row("6", claim, results)
    verdicts = [(s["scenario"], (s.get("dem") or {}).get("status")) for s in results.get("scenarios", {}).values()]
    # Only runs that reached a verdict are evidence; "not_run" and "failed" are not. An "ordered"
    # run (crystallized into sliding layers) is evidence against a steady disordered flow there.
    verdicts = [(sc, v) for sc, v in verdicts if v in ("ok", "not_steady", "ordered") and not sc["sidewalls"]]
    if not verdicts:
        return _row("6", claim, "no DEM runs", "not tested", "missing results")
    ev = ", ".join(f"{sc['id']}: {v}" for sc, v in verdicts)
    variants = [(vid, (v.get("dem") or {}).get("status")) for vid, v in (results.get("variant_scenes") or {}).items()
                if not (v.get("scenario") or {}).get("sidewalls", True) and (v.get("dem") or {}).get("status")]
    if variants:  # named side questions (e.g. another base): shown, never counted
        ev += "; scene variants (not counted): " + ", ".join(f"{vid}: {st}" for vid, st in variants)
    ok = all(v == "ok" for _, v in verdicts)
    return _row("6", claim, ev, "reproduced" if ok else "not reproduced",
                "only the angles run were tested (24°–28°); the edges 21° and 29° and the sidewall oscillations "
                "need longer paper-level runs; 'ordered' = the DEM flow crystallized into sliding layers "
                "(no steady disordered flow)")


#: Oscillation criterion of claim 6b: a run oscillates when its KE block means (10 (d/g)^½, about
#: their linear trend) scatter by more than this coefficient of variation. Steady flows measured
#: here (LAMMPS en0.7-th26, 3500 spheres, no sidewalls, averaging windows at the paper, standard
#: and quick levels) scatter by 2.0, 2.9 and 1.6 % before detrending; the sidewall scenes'
#: 3056 spheres change that noise by (3500/3056)^½ = 1.07. The paper's "intermittent
#: oscillations" are swings of the whole flow, above 5 %.
OSCILLATION_CV = 0.05


def claim_sidewall_oscillation(results: Results) -> dict[str, str]:
    claim = ("Sidewalls at 24°: intermittent oscillations of kinetic energy and height for e_n ≥ 0.6, a steady "
             "flow for e_n 0.5.")
    runs = [r for r in results.get("sidewall_runs", []) if abs(float(r.get("theta", 0)) - 24.0) < 0.5]
    if not runs:
        return _row("6b", claim, "no sidewall DEM run at 24°", "not tested",
                    "needs sidewall runs at 24° for e_n 0.5 and e_n ≥ 0.6")

    def outcome(r):
        o = r.get("oscillation") or {}
        if r.get("status") == "ordered":
            return "crystallized"
        if r.get("status") == "not_steady" or o.get("ke_cv", 0.0) > OSCILLATION_CV:
            return "oscillating"
        return "steady" if o else "unmeasured"

    def said(r, result):
        return (f"({r.get('level')}, {r.get('engine')}): {r.get('status')} → {result}"
                + (f", KE block CV {r['oscillation']['ke_cv']:.3f}" if r.get("oscillation") else ""))

    got = {r["en"]: outcome(r) for r in runs}
    ev = "; ".join(f"e_n {r['en']:g} " + said(r, got[r["en"]]) for r in runs)
    var = [r for r in results.get("variant_sidewall_runs") or [] if abs(float(r.get("theta", 0)) - 24.0) < 0.5]
    if var:  # named side questions (another channel width or base): shown, never counted
        ev += "; scene variants (not counted): " + "; ".join(f"{r['scenario']} " + said(r, outcome(r)) for r in var)
    if not any(en < 0.55 for en in got) or not any(en >= 0.55 for en in got):
        return _row("6b", claim, ev, "not tested", "needs both e_n 0.5 and e_n ≥ 0.6 at 24°")
    ok = all(v == ("oscillating" if en >= 0.55 else "steady") for en, v in got.items())
    return _row("6b", claim, ev, "reproduced" if ok else "not reproduced",
                f"oscillating = not steady, or KE block CV about the trend > {OSCILLATION_CV:g} (steady flows: "
                "1.6–2.9 %); crystallized = the flow ordered into sliding layers (neither)")


#: EKT routes and baselines compared region by region (fields with a meaning in every route).
EKT_ROUTES = ("bvp", "fipy")
BASELINES = ("mu_i", "ngf")
BASELINE_FIELDS = ("nu", "u")


def _rel(errs: Mapping[str, Any], region: str, fields=BASELINE_FIELDS) -> float:
    """Mean relative RMS error of ``fields`` in ``region`` (NaN if a field is missing or uncovered)."""
    vals = [errs.get(region, {}).get(f, {}).get("rel_rms") for f in fields]
    vals = [v for v in vals if v is not None and math.isfinite(v)]
    return float(np.mean(vals)) if len(vals) == len(fields) else float("nan")


def claim_ekt_beats_baselines(results: Results) -> dict[str, str]:
    claim = "EKT predicts the DEM base and top layers better than μ(I) and NGF."
    if _pipeline_level(results):
        return _pipeline_row("B1", claim, results)
    ev, checks = [], []
    for sid, s, d in _dem_profiles(results):
        errs = {**(s.get("errors") or {}), **(s.get("dem_bc_errors") or {})}
        routes = {**(s.get("routes") or {}), **(s.get("dem_bc_routes") or {})}
        ok = lambda r: r in errs and (routes.get(r) or {}).get("status") == "ok"  # noqa: E731
        # EKT: the BVP and FiPy with any closure or DEM boundary variant ("bvp (DEM ...)").
        ekt = [r for r in routes if r.split(" ")[0] in EKT_ROUTES and ok(r)]
        base = [r for r in BASELINES if ok(r)]
        if not ekt or not base:
            continue
        for reg in ("base", "top"):
            e_ekt = min(_rel(errs[r], reg) for r in ekt)
            e_base = min(_rel(errs[r], reg) for r in base)
            if not (math.isfinite(e_ekt) and math.isfinite(e_base)):
                continue
            ev.append(f"{sid} {reg}: EKT {e_ekt:.3f} vs baselines {e_base:.3f}")
            checks.append(e_ekt < e_base)
    if not checks:
        return _row("B1", claim, "no scenario with a steady EKT and a steady baseline solution and DEM", "not tested",
                    "needs DEM profiles and ok results of an EKT route and a baseline on the same scene")
    return _row("B1", claim, "; ".join(ev), "reproduced" if all(checks) else "not reproduced",
                "error = mean relative RMS of ν and u (T and Q have no meaning in μ(I)) per region, best EKT route "
                "(BVP, FiPy, any top closure or DEM boundary values) against best baseline (μ(I), NGF); every scene "
                "and both regions must favour EKT")


#: Core error below which "EKT reproduces the DEM core": 10 % relative RMS in ν, T and u, the
#: level of agreement the paper's Figs. 6–7 show between EKT and DEM (our DEM statistical error
#: at paper level is ~1 %, so the tolerance is the model's, not the data's).
CORE_TOL = 0.10


def _best_dem_boundary(errs: Mapping[str, Any], routes: Mapping[str, Any], marker: str) -> tuple[str, float] | None:
    """(name, core mean relative RMS of ν, T, u) of the steady solve with DEM boundary values
    (``marker`` in its name) that fits the DEM core best, or None."""
    best = None
    for name, e in errs.items():
        if marker not in name or (routes.get(name) or {}).get("status") != "ok":
            continue
        v = _rel(e, "core", ("nu", "T", "u"))
        if math.isfinite(v) and (best is None or v < best[1]):
            best = (name, v)
    return best


def claim_dem_boundaries_core(results: Results) -> dict[str, str]:
    claim = "With DEM's own boundary values (measured top and base), EKT reproduces the DEM core."
    if _pipeline_level(results):
        return _pipeline_row("B2", claim, results)
    ev, checks = [], []
    for sid, s, d in _dem_profiles(results):
        best = _best_dem_boundary(s.get("dem_bc_errors") or {}, s.get("dem_bc_routes") or {}, "(DEM ")
        if best:
            ev.append(f"{sid}: {best[0]} core rel. RMS {best[1]:.3f}")
            checks.append(best[1] < CORE_TOL)
    if not checks:
        return _row("B2", claim, "no continuum solution with DEM-measured boundaries yet", "not tested",
                    "needs a steady BVP or FiPy solution with the measured top closure or measured base")
    return _row("B2", claim, "; ".join(ev), "reproduced" if all(checks) else "not reproduced",
                f"mean relative RMS of ν, T, u in the core below {CORE_TOL:.0%} for the best variant per scene "
                "(the paper's level of EKT–DEM agreement)")



def claim_dem_boundaries_core_calibrated(results: Results) -> dict[str, str]:
    """Claim B2 with the DEM-calibrated laws (a named variant beside B2, never its verdict): the
    same criterion on the calibrated solves with DEM boundary values, with the printed laws' best
    per scene beside it, so a reader sees how far the laws move B2."""
    claim = ("With DEM's own boundary values (measured top and base), EKT reproduces the DEM core — with the "
             "DEM-calibrated laws")
    if _pipeline_level(results):
        return _pipeline_row("B2[calibrated]", claim, results)
    ev, checks = [], []
    for sid, s, d in _dem_profiles(results):
        cal = s.get("calibrated") or {}
        best = _best_dem_boundary(cal.get("errors") or {}, cal.get("routes") or {}, "DEM ")
        printed = _best_dem_boundary(s.get("dem_bc_errors") or {}, s.get("dem_bc_routes") or {}, "(DEM ")
        if best:
            was = f" (printed laws {printed[1]:.3f})" if printed else " (printed laws: no steady state)"
            ev.append(f"{sid}: {best[0]} core rel. RMS {best[1]:.3f}{was}")
            checks.append(best[1] < CORE_TOL)
    if not checks:
        return _row("B2[calibrated]", claim, "no calibrated solution with DEM-measured boundaries", "not tested",
                    "needs a steady calibrated BVP or FiPy solution with the measured top or base")
    return _row("B2[calibrated]", claim, "; ".join(ev), "reproduced" if all(checks) else "not reproduced",
                f"as B2: mean relative RMS of ν, T, u in the core below {CORE_TOL:.0%} for the best calibrated "
                "variant with DEM boundaries per scene")


#: Tolerance of the constitutive rows: a law "holds in the DEM core" when its fitted factor is
#: within 10 % of 1 for every e_n (the level of EKT–DEM agreement the paper's figures show, as
#: `CORE_TOL`; the factors' own errors are 1–5 %).
LAW_TOL = 0.10
#: The laws stated as rows beyond the paper: (row id, law key of `harness.constitutive_tests`, text).
LAW_ROWS = (("L21", "p", "eq. 21, p = f1 T"), ("L22", "s", "eq. 22, s = f2 T^½ u′ (the viscosity)"),
            ("L23", "Gamma", "eq. 23, Γ = f3 T^{3/2}/L with L of eq. 28"),
            ("L24", "Q", "eq. 24, Q = −f4 T^½ T′ − f5 T^{3/2} ν′ (where resolved)"))


def claim_constitutive_laws(results: Results) -> list[dict[str, str]]:
    """Beyond the paper: each constitutive law against the DEM core, from the fitted factors of
    `harness.constitutive_tests.fit_factors` over the sweep's steady scenes."""
    from harness import constitutive_tests as ct

    per = {}
    for sid, s in results.get("scenarios", {}).items():
        c = s.get("constitutive") or {}
        if c.get("status") == "ok" and not s["scenario"].get("sidewalls"):
            per[sid] = {"en": c["en"], "theta": c["theta"], "summary": c["summary_w1"]}
    rows = []
    fits = ct.fit_factors(per, "core") if per else []
    for cid, law, text in LAW_ROWS:
        claim = f"Beyond the paper: {text} holds in the DEM core within {LAW_TOL:.0%} (every e_n)."
        got = [f for f in fits if f["law"] == law and f["en"] != "all"]
        if not got:
            rows.append(_row(cid, claim, "no steady DEM core with the fields this law needs", "not tested",
                             "needs steady DEM profiles with Γ (pointwise tests)"))
            continue
        ev = "; ".join(f"e_n {f['en']:g}: factor {f['factor']:.3f} ± {f['factor_se']:.3f} ({f['n_scenes']} scenes)"
                       for f in got)
        ok = all(abs(f["factor"] - 1.0) <= LAW_TOL for f in got)
        rows.append(_row(cid, claim, ev, "reproduced" if ok else "not reproduced",
                         f"factor = DEM/law in the core, w = 1 d (eq. 17), weighted over the scenes; within {LAW_TOL:.0%} "
                         "of 1 at every e_n for 'reproduced'"))
    return rows


#: The committed existence maps (validation/bvp_existence.py, validation/bvp_vs_fipy.py).
EXISTENCE_DIR = layout.EXISTENCE_DIR
EXISTENCE_CLOSURES = ("printed", "printed_cos", "mfp_ballistic", "full_pressure")


def _existence_map(route: str, closure: str, directory: Path) -> dict[tuple[float, float], str] | None:
    """(e_n, θ) → status of a committed existence map, or None when the file is absent."""
    f = directory / f"existence_{route}_{closure}.csv"
    if not f.exists():
        return None
    out = {}
    with open(f, newline="") as fh:
        for r in csv.DictReader(fh):
            theta = r.get("theta") or r.get("theta_deg")
            if theta and r.get("en") and r.get("status"):
                out[(round(float(r["en"]), 3), round(float(theta), 3))] = r["status"]
    return out


def claim_existence_per_closure(results: Results, directory: Path | None = None) -> list[dict[str, str]]:
    """Claim 1a, closure by closure and route by route, from the committed existence maps.

    The paper's claim holds for a map when e_n = 0.5 is steady ("ok") at 24°, 26° and 28° and
    e_n = 0.7 is steady at 24° but not at 26° or 28°. A case absent from a map is "not tested".
    """
    if directory is None:
        # the committed maps belong to a sweep's report; a sweep with no scenarios tests nothing
        directory = EXISTENCE_DIR if results.get("scenarios") else Path("/nonexistent")
    claim = ("Full EKT has steady solutions for e_n = 0.5 at 24°, 26°, 28°, but for e_n = 0.7 only up to "
             "slightly above 24° — per top closure and route")
    want = {(0.5, 24.0): True, (0.5, 26.0): True, (0.5, 28.0): True,
            (0.7, 24.0): True, (0.7, 26.0): False, (0.7, 28.0): False}
    rows = []
    for closure in EXISTENCE_CLOSURES:
        for route in ("bvp", "fipy"):
            m = _existence_map(route, closure, directory)
            cid = f"1a[{route}, {closure}]"
            if m is None:
                rows.append(_row(cid, claim, f"no committed map existence_{route}_{closure}.csv", "not tested",
                                 "map not computed"))
                continue
            got = {k: m.get(k) for k in want}
            ev = "; ".join(f"e_n={k[0]}, θ={k[1]:g}°: {v or 'not run'}" for k, v in got.items())
            if any(v is None or v == "not_run" for v in got.values()):
                rows.append(_row(cid, claim, ev, "not tested", "a paper case is missing from the map"))
                continue
            ok = all((got[k] == "ok") == w for k, w in want.items())
            bad = [f"e_n={k[0]}, {k[1]:g}°" for k, w in want.items() if (got[k] == "ok") != w]
            rows.append(_row(cid, claim, ev, "reproduced" if ok else "not reproduced",
                             "every paper case as claimed" if ok else "differs at " + ", ".join(bad)))
    return rows

#: The committed theta_max table with the DEM-calibrated laws (`validation.calibrated_existence`).
CALIBRATED_EXISTENCE = "existence_calibrated.csv"


def _calibrated_status(row: dict[str, str], theta: float) -> str | None:
    """What a continuation row says of angle ``theta``: "ok" on the continued branch
    (theta_start <= theta <= theta_max), "no_steady_state" above its end or inside a scanned
    range with no solution, None (not tested) below the start of the branch."""
    hi = float(row["bracket_hi"]) if row.get("bracket_hi") else None
    if row.get("limit") == "no_solution":
        return "no_steady_state" if hi is not None and theta <= float(row["theta_start"]) and theta >= hi else None
    t0, tm = float(row["theta_start"]), (float(row["theta_max"]) if row.get("theta_max") else None)
    if tm is None or theta < t0 - 1e-9:
        return None
    return "ok" if theta <= tm + 1e-9 else "no_steady_state"


def claim_existence_calibrated(results: Results, directory: Path | None = None) -> list[dict[str, str]]:
    """Claim 1a with the DEM-calibrated constitutive laws (a named variant beside the printed laws'
    rows, never a new default), per top closure, from the committed theta_max table.

    A paper case is steady when it lies on the BVP continuation's branch (from theta_start up to
    theta_max, each step a verified solve); above theta_max the continued branch has ended, which
    does not exclude another branch (the row's why says so); below theta_start the table is silent.
    """
    if directory is None:
        directory = EXISTENCE_DIR if results.get("scenarios") else Path("/nonexistent")
    f = Path(directory) / CALIBRATED_EXISTENCE
    claim = ("Full EKT has steady solutions for e_n = 0.5 at 24°, 26°, 28°, but for e_n = 0.7 only up to "
             "slightly above 24° — with the DEM-calibrated laws")
    if not f.exists():
        return [_row("1a[calibrated]", claim, f"no committed {CALIBRATED_EXISTENCE}", "not tested",
                     "table not computed (python -m validation.calibrated_existence)")]
    with f.open() as fh:
        table = list(csv.DictReader(fh))
    want = {(0.5, 24.0): True, (0.5, 26.0): True, (0.5, 28.0): True,
            (0.7, 24.0): True, (0.7, 26.0): False, (0.7, 28.0): False}
    rows = []
    for top in sorted({r["top"] for r in table}):
        cid = f"1a[calibrated, {top}]"
        by = {(float(r["en"]), r["laws"]): r for r in table if r["top"] == top}
        got = {k: (_calibrated_status(by[(k[0], "calibrated")], k[1]) if (k[0], "calibrated") in by else None)
               for k in want}
        tmax = "; ".join(f"e_n={en:g}: θ_max {_fmt_tmax(by.get((en, 'calibrated')))} (printed laws "
                         f"{_fmt_tmax(by.get((en, 'printed')))})" for en in sorted({k[0] for k in by}))
        ev = "; ".join(f"e_n={k[0]}, θ={k[1]:g}°: {v or 'not tested'}" for k, v in got.items()) + "; " + tmax
        rule = ("; steady = on the BVP continuation branch from theta_start to theta_max (1/16° bisection); "
                "above theta_max that branch has ended, other branches are not excluded")
        bad = [f"e_n={k[0]}, {k[1]:g}°" for k, w in want.items() if got[k] is not None and (got[k] == "ok") != w]
        silent = [f"e_n={k[0]}, {k[1]:g}°" for k in want if got[k] is None]
        if bad:  # a decided case against the claim decides the row, whatever the silent ones say
            why = "differs at " + ", ".join(bad) + (f" (not tested: {', '.join(silent)})" if silent else "")
            rows.append(_row(cid, claim, ev, "not reproduced", why + rule))
        elif silent:
            rows.append(_row(cid, claim, ev, "not tested", "below the continuation's start or missing from the "
                             "table: " + ", ".join(silent) + rule))
        else:
            rows.append(_row(cid, claim, ev, "reproduced", "every paper case as claimed" + rule))
    return rows


def _fmt_tmax(row: dict[str, str] | None) -> str:
    if row is None:
        return "not computed"
    if not row.get("theta_max"):
        return f"none in [{row.get('bracket_hi')}, {row.get('theta_start')}]°"
    return f"{float(row['theta_max']):.2f}° ({row.get('limit')})"


CLAIMS: tuple[Callable[[Results], "dict[str, str] | list[dict[str, str]]"], ...] = (
    claim_existence_full, claim_existence_algebraic, claim_measured_base, claim_dem_layers,
    claim_scale_dependency, claim_wall_friction, claim_dem_range, claim_sidewall_oscillation,
    claim_ekt_beats_baselines,
    claim_dem_boundaries_core, claim_dem_boundaries_core_calibrated, claim_existence_per_closure,
    claim_existence_calibrated, claim_constitutive_laws,
)


#: The level the DEM claims are judged at: the paper's own parameters (full tile, k_n = 2e5).
CLAIM_LEVEL = "paper"
#: Claims whose evidence is the DEM of the paper's scenes without sidewalls.
DEM_CLAIMS = ("3", "4", "6", "B1", "B2", "L21", "L22", "L23", "L24")
#: Claims whose evidence is the DEM of the paper's sidewall scenes (at the best committed level
#: from ``SIDEWALL_MIN_LEVEL`` up: the paper's 27 500-sphere scene exceeds one machine, the
#: matrix's reduced sidewall family stands in for it and is named in the evidence).
SIDEWALL_CLAIMS = ("5", "6b")
SIDEWALL_MIN_LEVEL = "standard"
#: Continuum claims on the paper's cases (the model's parameters, no DEM).
CONTINUUM_CLAIMS = ("1a", "1b")
#: DEM statuses that are a verdict on a scene (a run that reached steady, never did, or ordered).
DEM_VERDICTS = ("ok", "not_steady", "ordered")


def _paper_ids() -> tuple[set[str], set[str]]:
    """(periodic, sidewall) ids of the paper's scenes (`harness.scenarios.paper_scenes`)."""
    from harness.scenarios import paper_scenes

    ps = paper_scenes()
    return {i for i, s in ps.items() if not s.sidewalls}, {i for i, s in ps.items() if s.sidewalls}


def split_scope(results: Results) -> tuple[dict[str, Any], dict[str, Any]]:
    """The sweep's results split into (paper, beyond): the paper's scenes alone, and every other
    scene of the sweep (a user's scene, a scene variant) in the same shape, so that one claim
    function evaluates either. Nothing of one half reaches the other: a verdict reads the paper
    half only."""
    periodic, walls = _paper_ids()
    paper_ids = periodic | walls
    scen = results.get("scenarios", {}) or {}
    variants = results.get("variant_scenes", {}) or {}
    sruns = results.get("sidewall_runs", []) or []
    vruns = results.get("variant_sidewall_runs", []) or []
    fits = results.get("wall_fits", []) or []
    paper = {**results, "scenarios": {k: v for k, v in scen.items() if k in paper_ids},
             "variant_scenes": {}, "variant_sidewall_runs": [],
             "sidewall_runs": [r for r in sruns if r.get("scenario") in paper_ids],
             "wall_fits": [f for f in fits if f.get("scenario") in paper_ids]}
    beyond = {**results, "scenarios": {**{k: v for k, v in scen.items() if k not in paper_ids}, **variants},
              "variant_scenes": {}, "variant_sidewall_runs": [],
              "sidewall_runs": [r for r in sruns if r.get("scenario") not in paper_ids] + list(vruns),
              "wall_fits": [f for f in fits if f.get("scenario") not in paper_ids]
              + [r for r in vruns if "mu_w" in r]}
    return paper, beyond


def _level_at_least(level: str | None, floor: str) -> bool:
    from harness.dem.fidelity import ORDER

    return level in ORDER and ORDER.index(level) >= ORDER.index(floor)


def _gate(cid: str, paper: Results) -> str | None:
    """Why the paper's scenes in this sweep cannot decide claim ``cid`` (None when they can)."""
    periodic, walls = _paper_ids()
    base = cid.split("[")[0]
    if base in DEM_CLAIMS:
        lvl = paper.get("fidelity")
        if lvl != CLAIM_LEVEL:
            return (f"the DEM claims are judged on the paper's {len(periodic)} scenes at {CLAIM_LEVEL} level; "
                    f"this sweep's DEM is at {lvl} level (shown under 'beyond the paper')")
        have = sorted(i for i in periodic if ((paper["scenarios"].get(i) or {}).get("dem") or {}).get("status")
                      in DEM_VERDICTS)
        if len(have) < len(periodic):
            return (f"{len(have)} of {len(periodic)} paper scenes have a DEM verdict at {CLAIM_LEVEL} level in this "
                    f"sweep (missing: {', '.join(sorted(periodic - set(have)))})")
    if base in SIDEWALL_CLAIMS:
        runs = paper.get("sidewall_runs") or []
        low = [r for r in runs if not _level_at_least(r.get("level"), SIDEWALL_MIN_LEVEL)]
        if runs and len(low) == len(runs):
            return (f"the sidewall claims are judged on the paper's sidewall scenes at {SIDEWALL_MIN_LEVEL} level "
                    f"or higher; this sweep has them only at {', '.join(sorted({str(r.get('level')) for r in low}))}")
    if base in CONTINUUM_CLAIMS:
        have = [i for i in periodic if i in paper["scenarios"]]
        if len(have) < len(periodic):
            return f"{len(have)} of {len(periodic)} paper scenes are in this sweep"
    return None


def _beyond(fn: Callable, beyond: Results, paper_row: dict[str, str]) -> str:
    """The same claim evaluated on the scenes beyond the paper (never a verdict: a reading)."""
    if paper_row["id"].split("[")[0] not in DEM_CLAIMS + SIDEWALL_CLAIMS:
        return ""  # the continuum claims are about the paper's cases, not about scenes
    if not beyond.get("scenarios") and not beyond.get("sidewall_runs"):
        return ""
    try:
        got = fn(beyond)
    except Exception as exc:  # an evidence path that fails on a user's scene must not sink the row
        return f"evaluation failed: {exc!r}"
    got = got if isinstance(got, list) else [got]
    row = next((r for r in got if r["id"] == paper_row["id"]), None)
    if row is None or row["verdict"] == "not tested":
        return ""
    lvl = beyond.get("fidelity")
    return f"{row['evidence']} (these scenes alone, {lvl} level, would read: {row['verdict']})"


#: The row id of each claim function (so that a claim whose evaluation fails keeps its id).
CLAIM_IDS = {claim_existence_full: "1a", claim_existence_algebraic: "1b", claim_measured_base: "2",
             claim_dem_layers: "3", claim_scale_dependency: "4", claim_wall_friction: "5", claim_dem_range: "6",
             claim_sidewall_oscillation: "6b", claim_ekt_beats_baselines: "B1", claim_dem_boundaries_core: "B2",
             claim_existence_per_closure: "1a[per closure]", claim_existence_calibrated: "1a[calibrated]",
             claim_dem_boundaries_core_calibrated: "B2[calibrated]",
             claim_constitutive_laws: "L"}


def claims_table(results: Results) -> list[dict[str, str]]:
    """One row per claim, judged on the paper's scenes only (`split_scope`): each row has
    ``id, claim, evidence, verdict, why`` from the paper's scenes and ``beyond``, the same claim
    read on every other scene of the sweep (a user's scene, a scene variant, a lower level), which
    never changes the verdict. A claim whose scenes are not all in the sweep is "not tested" with
    what is missing; a claim whose evaluation fails is "not tested" with the error as why."""
    paper, beyond = split_scope(results)
    only_beyond = paper.get("fidelity") != CLAIM_LEVEL
    rows = []
    for fn in CLAIMS:
        try:
            got = fn(paper)
            got = got if isinstance(got, list) else [got]
        except Exception as exc:  # a broken evidence path must not sink the report
            got = [_row(CLAIM_IDS.get(fn, fn.__name__), fn.__doc__ or fn.__name__, "evaluation failed", "not tested",
                        repr(exc))]
        for r in got:
            gate = _gate(r["id"], paper)
            extra = _beyond(fn, beyond, r)
            if gate is not None:
                if r["verdict"] != "not tested" and only_beyond and r["id"].split("[")[0] in DEM_CLAIMS:
                    extra = "; ".join(x for x in (f"{r['evidence']} (the paper's scenes at {paper.get('fidelity')} "
                                                  f"level would read: {r['verdict']})", extra) if x)
                r = {**r, "verdict": "not tested", "why": gate}
            rows.append({**r, "beyond": extra})
    return rows
