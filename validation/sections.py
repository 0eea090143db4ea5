"""Report sections that read DEM-side analyses and committed result files.

Each function takes the pipeline's results (and the report directory), writes its table(s) as
CSV/JSON beside the report and returns ``(title, html)``. Inputs that do not exist yet show as
"not yet computed" with the file or stage they would come from — never an exception. Pure
rendering: nothing is computed here beyond selecting and formatting rows.
"""

from __future__ import annotations

import html
import json
import math
import os
from pathlib import Path
from typing import Any

from harness import layout

from . import figures, report

RESULTS_DIR = layout.RESULTS_DIR
REPO = layout.REPO
STABILITY_JSON = layout.BENCH_DIR / "stability.json"
BAD_INPUT_DOC = REPO / "docs" / "bad_input.md"
MPI_SCALING_JSON = layout.BENCH_DIR / "mpi_scaling.json"
OVERHEAD_JSON = layout.BENCH_DIR / "overhead.json"


def _missing(what: str) -> str:
    return f"<p class='missing'><em>Not yet computed: {html.escape(what)}.</em></p>"


def _cols(rows: list[dict[str, Any]], first: tuple[str, ...] = ()) -> list[str]:
    cols = [c for c in first if any(c in r for r in rows)]
    for r in rows:
        cols += [k for k in r if k not in cols and not isinstance(r[k], (dict, list))]
    return cols


def dem_ladder(results: dict[str, Any], out_dir: Path) -> tuple[str, str]:
    title = "DEM fidelity ladder (accuracy against cost)"
    windows = {(r["level"], r["engine"], r["scenario"]): r.get("avg_window_verdict")
               for r in (results.get("dem_catalog") or {}).get("rows", []) if r.get("set") == "main"}
    rows = [{**r, "avg_window": windows.get((r["level"], r["engine"], r["scenario"]))}
            for r in results.get("dem_ladder") or []]
    report.write_table(out_dir, "dem_ladder", rows)
    if not rows:
        return title, _missing("the DEM ladder needs one scenario with DEM data at the paper level and at least one "
                               "other level (e.g. en0.7-th26 at smoke, quick, standard, paper; `harness dem-export`)")
    png = out_dir / "figures" / "dem_ladder.png"
    figures.plot_ladder(png, rows)
    cols = ["scenario", "engine", "level", "quantity", "value", "se", "paper", "difference", "sigma", "rel_difference",
            "wall_s", "particle_steps", "wall_s_chain", "particle_steps_chain", "status", "avg_window"]
    return title, ("<p>Each level's difference from the paper level; error bar σ = (se² + se_paper²)^½ from "
                   "block-averaging standard errors. Core: between 3 d above the base and 3 d below the surface. "
                   "<code>wall_s_chain</code>, <code>particle_steps_chain</code>: the cost with the runs the "
                   "level's run continues (a flow averaged again from its own end state; a start from another "
                   "level or scene is not counted, see the data-set table's <code>start</code>), plotted. "
                   "<code>avg_window</code>: the level's averaging window tested as a whole (data-set table): "
                   "where it is <code>drifting</code>, the difference includes the drift, not only the level's "
                   "physics.</p>"
                   + report.figure_html(png, "Relative difference from the paper level against wall time and "
                                        "particle-steps.", out_dir) + report.table_html(rows, cols, "status"))


def engine_agreement(results: dict[str, Any], out_dir: Path) -> tuple[str, str]:
    rows, cost = [], []
    for sid, e in results["scenarios"].items():
        ea = e.get("engine_agreement") or {}
        rows += [{"scenario": sid, **r} for r in ea.get("rows", [])]
        cost += [{"scenario": sid, **r} for r in ea.get("cost", [])]
    report.write_table(out_dir, "engine_agreement", rows)
    report.write_table(out_dir, "engine_cost", cost)
    title = "DEM engines: YADE vs LAMMPS at steady state"
    if not rows:
        later = (" (a run still averaging is compared provisionally in \"DEM engines in the committed data set, "
                 "level by level\")") if (results.get("engine_agreement_provisional") or {}).get("rows") else ""
        return title, _missing("no scenario has DEM profiles from both engines at this fidelity (e.g. YADE and "
                               "LAMMPS paper-level runs of en0.7-th26, exported with `harness dem-export`)" + later)
    body = ("<p>Difference of the two engines' core ν, u, T and base u_b, Q_b in units of the combined "
            "block-averaging standard error z = Δ/(se_A² + se_B²)^½ (agree: |z| ≤ 3). <code>steady</code> = both "
            "runs passed the steady-state test; a non-steady pair is no evidence about steady flow.</p>"
            + report.table_html(rows, _cols(rows, ("scenario", "quantity", "steady"))))
    body += "<h3>Cost of the paired runs</h3>" + report.table_html(cost, _cols(cost, ("scenario", "engine")))
    return title, body


def dem_data_set(results: dict[str, Any], out_dir: Path) -> tuple[str, str]:
    """Every committed DEM entry (main set and named variants) with its verdict and layering."""
    title = "The committed DEM data set (every level, engine and variant)"
    cat = results.get("dem_catalog") or {}
    rows = cat.get("rows") or []
    report.write_table(out_dir, "dem_data_set", rows)
    if not rows:
        return title, _missing("no committed DEM entries (validation/results/dem_<level>/<engine>/<scenario>/, "
                               "`harness dem-export`)")
    from harness.dem import order

    body = ("<p>One row per committed run: <code>ordered</code> = the flow crystallized into sliding layers "
            f"(layering order ψ<sub>z</sub> ≥ {order.ORDERED_PSI:g} at every check over ≥ {order.ORDERED_SPAN:g} "
            "(d/g)<sup>½</sup>, <code>harness.dem.order</code>) and was stopped, not averaged; <code>set</code> names a variant that answers a side question (e.g. a "
            "continuation path) and never stands in for a scene's entry. Core values: time means over the "
            "averaging snapshots, relative s.e. by blocking (the stopping rule's slab profiles, "
            "<code>harness.dem.profiles</code>); between sidewalls T is the fluctuation about the local mean "
            "velocity u(y, z). Sidewall runs recorded before that definition show no T_core and no max rel. "
            "s.e. (their slab T counted the spanwise shear as temperature); their ν and u are means over "
            "the whole channel width. The slab values are the stopping rule's, recorded by the version that "
            "ran (1 d slabs: the core gains or loses a whole slab as h crosses a slab centre, and T about the "
            "slab mean counts the shear inside a slab); <code>cg_*</code>: h and the core of the w = 1 d profile "
            "with the eq. 17 correction (<code>harness.dem.agreement</code>), what every comparison in this "
            "report uses; <code>cg_code</code>: the hash of the coarse-graining code that made the entry's "
            "profiles (<code>mixed:…</code> for partial averages made by different versions), "
            "<code>cg_current</code>: whether that is today's code (an entry keeps the profiles it was "
            "exported with: its snapshots are not kept). <code>avg_ke_drift</code> ± <code>avg_ke_drift_ci</code>: "
            "the kinetic energy's drift over the averaging window itself (fitted trend × window length, 90 % "
            "half-width, both relative to its mean) and <code>avg_window_verdict</code>, the whole window "
            "tested at the level's tolerance (<code>harness.dem.steady.window_verdict</code>): each run passed the "
            "steady-state test on its trailing window before averaging, yet a flow still relaxing slowly "
            "drifts through its average. <code>steady</code>: a drift beyond the test's resolution is ruled "
            "out (<code>avg_window_steady</code>); <code>drifting</code>: KE or h is shown to drift by more "
            "than the tolerance (one-sided level 0.01), so the entry's means describe the window's middle, "
            "not a steady state; <code>open</code>: the window is too noisy to tell; <code>avg_ke_tau</code>: "
            "KE's correlation time over the window (a window of fewer than ~10 of them tells a slow wander "
            "from a drift poorly); <code>*_core_tau</code> and <code>core_se_converged</code>: from the window's "
            "per-snapshot slab profiles (kept in entries exported since they are, <code>slab_series.npz</code>), "
            "each core field's correlation time and whether blocking found its plateau for all three — where "
            "it did not, the s.e. are those of the largest blocks and biased low (an AR(1) with τ = 60 "
            "(d/g)<sup>½</sup> sampled as a paper window, 250 snapshots 2 apart: median s.e. 30 % low, "
            "90 % intervals cover 73 %). Runs since this test "
            "was added start their averaging again once when the window drifts (<code>avg_restarts</code> "
            "in the provenance) and name the verdict in their message.</p>"
            + report.table_html(rows, _cols(rows, ("set", "level", "engine", "scenario", "status")), "status"))
    body += _time_to_steady(rows, cat.get("in_progress") or [], out_dir)
    running = cat.get("in_progress") or []
    report.write_table(out_dir, "dem_in_progress", running)
    if running:
        body += ("<h3>Runs in progress</h3><p>Not yet in the data set: runs kept in the resume bundle "
                 "(<code>validation/results/resume_bundle/</code>) when the last work session stopped, from their "
                 "saved state. <code>kept_as_chunks</code>: snapshots of the averaging window kept as partial "
                 "averages (<code>harness.dem.chunks</code>), so the window continues when the run resumes.</p>"
                 + report.table_html(running, _cols(running, ("level", "engine", "scenario", "phase"))))
    lay = cat.get("layering") or {}
    if lay:
        png = out_dir / "figures" / "dem_layering.png"
        figures.plot_layering(png, lay)
        body += report.figure_html(png, "Layering order ψ_z of the core (top) and kinetic energy (bottom) against "
                                   "time; dotted: the threshold of the ordered verdict.", out_dir)
    return title, body


def start_kind(row: dict[str, Any]) -> str:
    """The kind of a catalog row's start (`harness.dem.starts.KINDS`): its ``start_kind`` column,
    else read from the start's label (rows of tables written before that column).

    >>> start_kind({"start": "rest"}), start_kind({"start": "continuum bvp (full_pressure top, h = 18.1)"})
    ('rest', 'continuum')
    >>> start_kind({"start": "lammps a/paper at t = 9"}), start_kind({"start": "x", "start_kind": "own end state"})
    ('another run', 'own end state')
    """
    if row.get("start_kind"):
        return str(row["start_kind"])
    label = row.get("start")
    if not label or label == "rest":
        return "rest"
    return "continuum" if str(label).startswith("continuum") else "another run"


def _chain_origin(rows: list[dict[str, Any]], r: dict[str, Any]) -> dict[str, Any] | None:
    """For a row continued from its own scene's steady end state (a fresh averaging window), the
    row of the window it continued — the first run of the chain, whose time to steady is a
    relaxation — from the named sets that keep earlier windows; None if none is committed."""
    key = (r.get("level"), r.get("engine"), r.get("scenario"))
    cands = [o for o in rows if o is not r and (o.get("level"), o.get("engine"), o.get("scenario")) == key
             and o.get("t_steady") is not None and start_kind(o) in ("rest", "another run")
             and o.get("set") in EARLIER_WINDOW_SETS]
    return min(cands, key=lambda o: EARLIER_WINDOW_SETS.index(o["set"])) if cands else None


#: Named sets that keep an earlier window of a main entry's run (most recent first).
EARLIER_WINDOW_SETS = ("earlier_window", "first_window")


def _time_to_steady(rows: list[dict[str, Any]], running: list[dict[str, Any]], out_dir: Path) -> str:
    """Flow time to the steady verdict by level and kind of start (committed runs, and bundled
    runs that have passed it)."""
    import statistics

    groups: dict[tuple[str, str], list[tuple[str, float]]] = {}
    allrows = list(rows) + [dict(r, set="in progress") for r in running]
    for r in allrows:
        kind = start_kind(r)
        # main entries, running ones, and a named set's repeat of a scene from a continuum start
        if r.get("t_steady") is None or (r.get("set", "main") not in ("main", "in progress") and kind != "continuum"):
            continue
        tag = (" (running)" if r.get("set") == "in progress" else
               f" ({r.get('set')})" if r.get("set", "main") not in ("main",) else "")
        if kind == "own end state":
            # a fresh window of a flow that was already steady: its time is the test's minimum
            # window; the chain's first run says how long the flow took
            o = _chain_origin(allrows, r)
            if o is None:
                continue
            r, kind, tag = o, start_kind(o), f" ({o.get('set')}, the window before the main entry's)"
        key = (r.get("level"), kind)
        groups.setdefault(key, []).append((f"{r.get('scenario')}{tag}", float(r["t_steady"])))
    table = [{"level": lv, "start": kind, "runs": len(v), "median_t_steady": statistics.median(t for _, t in v),
              "min": min(t for _, t in v), "max": max(t for _, t in v),
              "scenes": "; ".join(f"{s} {t:.0f}" for s, t in sorted(v))}
             for (lv, kind), v in sorted(groups.items(), key=lambda kv: (str(kv[0][0]), kv[0][1]))]
    report.write_table(out_dir, "time_to_steady", table)
    if not table:
        return ""
    pairs = _continuum_pairs(rows)
    report.write_table(out_dir, "time_to_steady_pairs", pairs)
    paired = ("<p>Scene by scene: each run started from the continuum against the same scene's main entry "
              "(same level and engine, started from a steady neighbour or from rest; where the main entry is a "
              "fresh window continued from its own steady end state, the window before it, <code>main_set</code>), "
              "the median time of the "
              "level's runs from rest (<code>rest_runs</code> of them), and whether the continuum start needed "
              "three times less flow time than the main entry. Table: time_to_steady_pairs.csv.</p>"
              + report.table_html(pairs, _cols(pairs, ("level", "engine", "scenario")))) if pairs else ""
    return ("<h3>Time to the steady verdict, by start</h3><p>Flow time (d/g)<sup>½</sup> from the tilt (or the "
            "start's time) to the steady-state verdict: from rest (settled, then tilted), from another run's end "
            "state (a neighbouring angle or e_n, or a shorter level), or from a packing of a continuum solution "
            "(<code>harness run --from-continuum ROUTE</code>, <code>harness.dem.continuum_start</code>). "
            "The verdict's test needs a trailing window of the level's length, so no start can pass it sooner "
            "than that. Table: time_to_steady.csv.</p>" + report.table_html(
                table, ["level", "start", "runs", "median_t_steady", "min", "max", "scenes"]) + paired)


def _continuum_pairs(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """(continuum start, main entry) of each scene that has both, with the ratio of their times."""
    main = {}
    for r in rows:
        if r.get("set", "main") == "main" and r.get("t_steady") is not None:
            o = _chain_origin(rows, r) if start_kind(r) == "own end state" else r
            if o is not None:
                main[(r.get("level"), r.get("engine"), r.get("scenario"))] = o
    import statistics

    rest: dict[tuple, list[float]] = {}
    for r in main.values():
        if start_kind(r) == "rest":
            rest.setdefault((r.get("level"), r.get("engine")), []).append(float(r["t_steady"]))
    out = []
    for r in rows:
        if start_kind(r) != "continuum" or r.get("t_steady") is None:
            continue
        m = main.get((r.get("level"), r.get("engine"), r.get("scenario")))
        if m is None or m is r:
            continue
        tc, tm = float(r["t_steady"]), float(m["t_steady"])
        out.append({"level": r.get("level"), "engine": r.get("engine"), "scenario": r.get("scenario"),
                    "set": r.get("set"), "start": r.get("start"), "t_steady_continuum": tc, "t_steady_main": tm, "main_start": start_kind(m), "main_set": m.get("set"),
                    "speed_up": tm / tc if tc > 0 else None,
                    "t_steady_rest_median": statistics.median(rest[(r.get("level"), r.get("engine"))])
                    if rest.get((r.get("level"), r.get("engine"))) else None,
                    "rest_runs": len(rest.get((r.get("level"), r.get("engine")), [])),
                    "target_3x_met": bool(tc > 0 and tm / tc >= 3.0)})
    return sorted(out, key=lambda d: (str(d["level"]), str(d["engine"]), str(d["scenario"]), str(d["set"])))


def engine_agreement_committed(results: dict[str, Any], out_dir: Path) -> tuple[str, str]:
    """YADE against LAMMPS wherever the committed data set has both, at any level."""
    title = "DEM engines in the committed data set, level by level"
    ea = results.get("engine_agreement_committed") or {}
    rows, cost = ea.get("rows") or [], ea.get("cost") or []
    report.write_table(out_dir, "engine_agreement_committed", rows)
    report.write_table(out_dir, "engine_cost_committed", cost)
    prov = _provisional_agreement(results, out_dir)
    if not rows:
        return title, _missing("no level and scenario with committed entries from both engines") + prov
    starts = "; ".join(f"{r['level']} {r['scenario']} {r['engine']}: from {r['start']}" for r in
                       (results.get("dem_catalog") or {}).get("rows", [])
                       if r.get("set") == "main" and (r["level"], r["scenario"]) in {(x["level"], x["scenario"])
                                                                                     for x in rows})
    return title, ("<p>Each pair's runs and where they started (a state exported from one engine and imported by "
                   f"the other keeps the particles, the contacts start afresh): {html.escape(starts)}. Each run "
                   "passed its own steady-state test before averaging; <code>window_&lt;engine&gt;</code>: its "
                   "averaging window tested as a whole (steady / drifting / open, as in the data-set table: "
                   "a drifting window's means describe its middle, not a steady state). z = Δ/σ, "
                   "σ = (se_A² + se_B²)^½; agree: |z| ≤ 3.</p>"
                   + report.table_html(rows, _cols(rows, ("level", "scenario", "quantity", "steady")))
                   + _engine_profiles(out_dir, ea.get("profiles") or {})
                   + _window_repeats(results, out_dir)
                   + "<h3>Cost of the paired runs</h3><p><code>steps_per_s</code>: the run's total, over whatever "
                   "ran beside it on the machine; <code>avg_steps_per_s</code>: median over the run's averaging "
                   "segments (the steady flow) run with <code>ranks</code> threads (YADE) or MPI ranks (LAMMPS). "
                   "Rates of one engine drift by tens of per cent with the machine's load; the like-for-like "
                   "ratio is the paired benchmark's (<code>benchmarks/bench_lammps.py</code>: the engines "
                   "alternate on the same scene).</p>"
                   + report.table_html(cost, _cols(cost, ("level", "scenario", "engine"))) + prov)


def _window_repeats(results: dict[str, Any], out_dir: Path) -> str:
    """The same flow over two averaging windows (`validation.stage_compare.window_repeats`)."""
    rows = (results.get("window_repeats") or {}).get("rows") or []
    spread = (results.get("window_repeats") or {}).get("spread") or []
    report.write_table(out_dir, "window_repeats", rows)
    report.write_table(out_dir, "window_spread", spread)
    if not rows:
        return ""
    return ("<h3>The same flow, two averaging windows: a test of the error bars</h3><p>An entry of a named set "
            "that repeats a main entry's level, engine and scene over another averaging window of the same "
            "flow (<code>earlier_window</code>: the window before the main entry's, kept when the run was averaged "
            "again from its end state; <code>first_window</code>: the one before that; <code>from_continuum</code>: the "
            "same scene run from a packing built from the BVP solution instead of from a neighbour's end state, "
            "another trajectory to the same steady flow, so a large |z| there would be a different end state). "
            "Two windows of one steady flow differ only by noise, so z = Δ/σ with σ from both windows' "
            "block-averaging standard errors tests those errors themselves: |z| ≤ 3 is expected; larger |z| "
            "means the s.e. miss a long correlation, or one window was not yet steady (its "
            "<code>window_*</code> verdict says which: a drifting window that disagrees with a steady one "
            "was still relaxing). <code>main</code>: the main entry, "
            "<code>repeat</code>: the set's; <code>t_*</code>: their windows (d/g)<sup>½</sup>; "
            "<code>window_*</code>: their verdicts.</p>"
            + report.table_html(rows, _cols(rows, ("set", "level", "engine", "scenario", "quantity")))
            + "<p>All windows of one flow together: the standard deviation of their values "
            "(<code>sd_between</code>) against the rms of their quoted s.e. (<code>se_rms</code>); "
            "<code>ratio</code> ≈ 1 when the s.e. describe the window-to-window scatter (with 2–3 windows "
            "the sd itself is uncertain by a factor ~2), well above 1 when they are too small.</p>"
            + report.table_html(spread, _cols(spread, ("level", "engine", "scenario", "quantity"))))


#: How the report names the DEM engines.
ENGINE_NAMES = {"lammps": "LAMMPS", "yade": "YADE"}


def _engine_profiles(out_dir: Path, profiles: dict, suffix: str = "", labels: dict | None = None) -> str:
    """One figure per pair {key: {engine: w = 1 d profile}} of two engines' profiles (symbols,
    ±1 s.e.); a key is (level, scenario) or (level, scenario, engine in progress)."""
    html_ = ""
    for key, frames in sorted(profiles.items()):
        fid, sid = key[:2]
        names = {e: f"{ENGINE_NAMES.get(e, e)} ({fid}){(labels or {}).get(e, '')}" for e in frames}
        (a, fa), *others = frames.items()
        png = out_dir / "figures" / f"engine_profiles_{fid}_{sid}{suffix}.png"
        figures.plot_profiles(png, f"{sid}, {fid} level: the two DEM engines (w = 1 d, eq. 17)", fa, {},
                              dem_label=names[a], dem_others={names[e]: f for e, f in others})
        html_ += report.figure_html(png, f"{sid} at {fid} level: ν, T, u of both engines (±1 s.e.). Data: "
                                    f"{png.with_suffix('.csv').name}.", out_dir)
    return html_


def _drop_stale_provisional(out_dir: Path, profiles: dict) -> None:
    """Remove the figures (png and csv) of provisional pairs that are no longer in progress: once a run
    is exported its pair is a committed one, and a figure left from an earlier report would show it twice."""
    keep = {f"engine_profiles_{fid}_{sid}_provisional_{eng}" for fid, sid, eng in profiles}
    for f in (out_dir / "figures").glob("engine_profiles_*_provisional_*"):
        if f.stem not in keep:
            f.unlink()


def _provisional_agreement(results: dict[str, Any], out_dir: Path) -> str:
    """The subsection of runs still averaging (resume bundle) against the other engine's entry."""
    title = "<h3>Provisional: a run still averaging against the committed other engine</h3>"
    pa = results.get("engine_agreement_provisional") or {}
    if pa.get("status") == "failed":
        return title + _missing(f"the provisional comparison failed: {pa.get('message')}")
    rows = pa.get("rows") or []
    report.write_table(out_dir, "engine_agreement_provisional", rows)
    _drop_stale_provisional(out_dir, pa.get("profiles") or {})
    if not rows:
        return ""
    figs = "".join(_engine_profiles(out_dir, {key: frames}, f"_provisional_{key[2]}",
                                    {key[2]: f", in progress: {frames[key[2]].attrs.get('n_snapshots')} snapshots"})
                   for key, frames in (pa.get("profiles") or {}).items())
    return (title + "<p>A run kept in the resume bundle (see \"Runs in progress\") compared with the finished "
            "entry of the other engine at the same level and scenario, from the partial averages it keeps so far "
            "(<code>n_snapshots</code> from <code>t_first</code> to <code>t_last</code>; <code>cg_code</code>: "
            "the CG code that made them, <code>mixed:…</code> when parts were made by different versions): the "
            "same regions and estimators as a finished pair, with the larger standard errors of a shorter "
            "average. It is no verdict until the run finishes and is exported. Data: "
            "<code>engine_agreement_provisional.csv</code>.</p>"
            + report.table_html(rows, _cols(rows, ("level", "scenario", "engine_in_progress", "n_snapshots",
                                                   "t_first", "t_last", "quantity", "steady"))) + figs)


#: The paper's measured base values at e_n = 0.7, θ = 26° (Fig. 8).
PAPER_BASE = {"u_b": 2.26, "Q_b": -0.13}


def base_handoff(results: dict[str, Any], out_dir: Path) -> tuple[str, str]:
    """The base both sides describe (per base family: n_base, measured gap l, ψ) and the
    sharp-interface base values the DEM hands to EKT, beside the kernel values at z_b per width."""
    import math

    title = "The base handed to EKT: one base, sharp-interface values"
    fam: dict[tuple, dict[str, Any]] = {}
    rows = []
    every = {**results.get("scenarios", {}), **(results.get("variant_scenes") or {})}
    for sid, e in every.items():
        sc = e.get("scenario") or {}
        if "n_base" in sc:
            key = (sc["n_base"], sc.get("lx"), sc.get("ly"), sc["sidewalls"])
            f = fam.setdefault(key, {"n_base": sc["n_base"], "tile": f"{sc.get('lx'):g} x {sc.get('ly'):g} d",
                                     "sidewalls": sc["sidewalls"], "l_measured": sc["base_gap_measured"],
                                     "psi_measured": math.asin(min(1.0, (1 + sc["base_gap_measured"]) / 2)),
                                     "l_stated": sc["edge_gap_stated"],
                                     "psi_printed": math.asin(min(1.0, (1 + sc["edge_gap_stated"]) / 2)), "scenes": 0})
            f["scenes"] += 1
        b = (e.get("dem") or {}).get("base_sharp")
        if not b:
            continue
        r = {"scenario": sid, **{k: v for k, v in b.items() if not isinstance(v, (dict, list))}}
        if sc.get("en") == 0.7 and sc.get("theta") == 26.0 and not sc.get("sidewalls"):
            r.update(paper_u_b=PAPER_BASE["u_b"], paper_Q_b=PAPER_BASE["Q_b"])
        rows.append(r)
    frows = sorted(fam.values(), key=lambda f: (f["sidewalls"], f["n_base"]))
    report.write_table(out_dir, "base_families", frows)
    prows = [{"scenario": sid, **{k: v for k, v in ((e.get("dem") or {}).get("base_plane") or {}).items()
                                  if not isinstance(v, (dict, list))}}
             for sid, e in every.items() if (e.get("dem") or {}).get("base_plane")]
    report.write_table(out_dir, "base_plane", prows)
    report.write_table(out_dir, "base_handoff", rows)
    text = ("<p>Every scene's glued layer is generated once (<code>harness.base_layer</code>) and both engines "
            "receive its coordinates; its mean edge gap l (Delaunay neighbours, each pair once) gives Richman's "
            "sin ψ = (1 + l)/2, which EKT uses for that scene (the printed ψ, from the stated l, is the named "
            "variant <code>--psi printed</code>).</p>" + report.table_html(frows, _cols(frows, ("n_base", "tile"))))
    if prows:
        text += ("<h3>The base plane the flow meets: glued and trapped spheres</h3><p>Where the glued spheres "
                 "leave a gap wider than a sphere, a flowing sphere drops in and rests on the floor, in the glued "
                 "layer's plane (<code>harness.dem.base_plane</code>: centre below z = 1 d); the paper says so too "
                 "(Sec. 2.1: gaps \"are generally filled during the simulations\"). <code>n_trapped</code> and "
                 "<code>gap_effective</code>, <code>psi_effective</code>: the entry's end state (its checkpoint), "
                 "Delaunay gap over glued and trapped spheres; <code>n_trapped_mean</code>, "
                 "<code>u_trapped</code>: the averaging window's mean number and down-slope velocity of the "
                 "trapped spheres (w = 0.1 d profile). EKT with the effective ψ is the DEM-boundary variant "
                 "<code>full_pressure top, trapped-base psi</code>, beside <code>full_pressure top</code> "
                 "(the same top closure, the glued layer's ψ; Richman's base conditions otherwise unchanged; "
                 "the printed top has no steady state at most paper cases, whatever the base).</p>"
                 + report.table_html(prows, _cols(prows, ("scenario", "n_glued", "n_trapped", "n_trapped_mean",
                                                          "gap_glued", "gap_effective", "psi_glued",
                                                          "psi_effective", "u_trapped"))))
    if not rows:
        return title, text + _missing("sharp-interface base values (no DEM profiles in this sweep)")
    text += ("<p>Base values in the sharp-interface sense (Weinhart et al. 2012). At the base contacts, "
             "kernel-free sums: s_b = basal drag (against s_b_momentum = sin θ × the flowing weight per area); slip "
             "work = −Σ F_x v_x / A and u_b_work = slip work / s_b (the drag-weighted slip velocity); D_b = −Σ F·v / A; "
             "Q_b_base = Σ (F_y v_y + F_z v_z) / A = slip work − D_b (the fluctuation energy the contacts give the "
             "flow). Handed to EKT at z_b = 1.5 d: u_b, Q_b, T_b, the fields at z_b as w → 0 (w = 0.1 d, the change "
             "from 0.25 d added to the error); the kernel values at each width are beside (<code>*_cg_w1</code> … "
             "<code>*_cg_w01</code>); first_layer_loss = Q_b_base − Q_b is what the collisions between the contacts "
             "and z_b take. Entries exported before the width ladder and the contact powers have s_b and D_b only "
             "(u_b_source says so); their DEM-base solves still take the w = 1 values at z_b. The paper's Fig. 8 "
             "values (e_n 0.7, 26°) are shown beside; docs/base_handoff.md discusses which definition they used.</p>"
             + report.table_html(rows, _cols(rows, ("scenario", "s_b", "s_b_momentum", "D_b", "slip_work", "u_b_work",
                                                    "Q_b_base", "u_b", "Q_b", "T_b", "first_layer_loss", "u_b_source",
                                                    "paper_u_b", "paper_Q_b"))))
    return title, text


def constitutive_laws(results: dict[str, Any], out_dir: Path, fig_dir: Path) -> tuple[str, str]:
    """EKT's constitutive laws against the DEM, point by point (`harness.constitutive_tests`):
    per scene and region the median DEM/law ratio, the factors fitted over the paper scenes'
    cores (per law, and per law and e_n), and the figure of the ratios against ν."""
    from harness import constitutive_tests as ct
    from harness.scenarios import paper_scenes

    title = "Constitutive laws against DEM"
    paper = set(paper_scenes())
    every = {**results.get("scenarios", {}), **(results.get("variant_scenes") or {})}
    rows, per_paper, fig_scenes = [], {}, {}
    for sid, e in every.items():
        c = e.get("constitutive") or {}
        if c.get("status") != "ok":
            continue
        kind = "paper" if sid in paper else "beyond the paper"
        for name in ("w1", "w01"):
            for r in c.get(f"summary_{name}", []):
                rows.append({"scenario": sid, "kind": kind, "width": name, "en": c["en"], "theta": c["theta"], **r})
        if sid in paper:
            per_paper[sid] = {"en": c["en"], "theta": c["theta"], "summary": c["summary_w1"]}
            fig_scenes[sid] = {"en": c["en"], "points": c["points_w1"]}
    report.write_table(out_dir, "constitutive_ratios", rows)
    if not rows:
        return title, _missing("pointwise constitutive tests (no steady DEM profile with Γ in this sweep)")
    fits = ct.fit_factors(per_paper, "core") if per_paper else []
    report.write_table(out_dir, "constitutive_factors", fits)
    text = ("<p>Each law's prediction at the DEM's own ν, T, u′ against the DEM's measured value, point by point "
            "(w = 1 d with eq. 17; w = 0.1 d shown, never fitted: its ν is a density of centres in the layers). "
            "A ratio of 1 is the law. Factors: inverse-variance weighted mean of the paper scenes' core ratios, "
            "the error at least the between-scene scatter / √n; <code>differs</code> = more than two errors "
            "from 1. Eq. 24 is evaluated only where its predicted flux exceeds three times its propagated "
            "error; eq. 20 (the balance itself) where Q′ is resolved, which in the cores it is not.</p>")
    text += report.table_html(fits, _cols(fits, ("law", "en", "factor", "factor_se", "differs", "n_scenes")))
    if fig_scenes:
        png = fig_dir / "constitutive_laws.png"
        laws = ("p", "s", "Gamma", "L")
        figures.plot_constitutive(png, fig_scenes, laws, ct.LAWS)
        text += report.figure_html(png, "DEM/law ratio against ν for eqs. 21, 22, 23 and 28 (paper scenes, w = 1 d; "
                                   "filled: core, open: base and top layers; every sixth point). Look at how far "
                                   "each e_n's cloud sits from 1 and whether it moves with ν.", out_dir)
        qpng = fig_dir / "constitutive_q.png"
        figures.plot_constitutive(qpng, fig_scenes, ("Q",), ct.LAWS, every=1)
        text += report.figure_html(qpng, "Eq. 24, the energy flux against −f4 T^½ T′ − f5 T^{3/2} ν′: every point where "
                                   "the predicted flux exceeds three times its propagated error (paper scenes, "
                                   "w = 1 d; filled: core, open: base and top layers). A ratio above 1: the DEM "
                                   "conducts more fluctuation energy than the law.", out_dir)
    core = [r for r in rows if r["region"] == "core" and r["width"] == "w1"]
    text += "<h3>Per scene, core, w = 1 d</h3>" + report.table_html(core, _cols(core, ("scenario", "kind", "law", "ratio",
                                                                                       "ratio_se", "n_points")))
    return title, text


def calibrated_laws(results: dict[str, Any], out_dir: Path) -> tuple[str, str]:
    """EKT with the DEM-calibrated laws (`validation.stage_calibrated`): the factors, each steady
    paper scene's calibrated solves against its printed-law counterparts, and the split of the
    B2 misfit law by law."""
    from .stage_calibrated import swap_table

    title = "EKT with DEM-calibrated laws (a named variant)"
    lf = results.get("law_factors") or {}
    report.atomic_write_text(out_dir / "law_factors.json", json.dumps(report.json_clean(lf), indent=2) + "\n")
    frows = [{"e_n": en, **{k: v for k, v in r.items() if not isinstance(v, list)}, "notes": "; ".join(r.get("notes", []))}
             for en, r in (lf.get("by_en") or {}).items()]
    if not frows:
        return title, _missing("calibration factors (no steady paper scene with pointwise constitutive tests)")
    rows, swaps = [], []
    for sid, e in results.get("scenarios", {}).items():
        cal = e.get("calibrated") or {}
        if not cal.get("routes"):
            continue
        printed_errs = {**(e.get("errors") or {}), **(e.get("dem_bc_errors") or {})}
        printed_routes = {**(e.get("routes") or {}), **(e.get("dem_bc_routes") or {})}
        for name, r in cal["routes"].items():
            route, variant = name.split(" (calibrated, ")
            variant = variant.rstrip(")")
            twin = route if variant == "Richman base, printed top" else f"{route} ({variant})"
            row = {"scenario": sid, "route": route, "variant": variant, "status": r.get("status"),
                   "printed_status": (printed_routes.get(twin) or {}).get("status")}
            for f in ("nu", "T", "u"):
                ce = ((cal.get("errors") or {}).get(name, {}).get("core", {}).get(f) or {}).get("rel_rms")
                pe = (printed_errs.get(twin, {}).get("core", {}).get(f) or {}).get("rel_rms")
                if r.get("status") == "ok":
                    row[f"core_rel_rms_{f}"] = ce
                if row["printed_status"] == "ok":
                    row[f"printed_core_rel_rms_{f}"] = pe
            rows.append(row)
        swaps += swap_table(sid, e, cal)
    report.write_table(out_dir, "calibrated_factors", frows)
    report.write_table(out_dir, "calibrated_routes", rows)
    report.write_table(out_dir, "calibrated_swaps", swaps)
    text = ("<p>The laws of eqs. 21–24 multiplied by the factors the DEM's cores give (section 'Constitutive laws "
            "against DEM'; <code>law_factors.json</code>), one set per e_n: <code>k_p</code> on f1, <code>k_s</code> "
            "on f2, <code>k_gamma</code> on f3, <code>k_q</code> on f4 and f5 (<code>harness solve --k-p … --k-s … "
            "--k-gamma … --k-q …</code>). Never the default: the printed laws stay the model the claims are judged "
            "on. Core relative rms of ν, T, u against the DEM, calibrated beside printed (empty where that route "
            "has no steady state).</p>" + report.table_html(frows, _cols(frows, ("e_n", "k_p", "k_s", "k_gamma", "k_q"))))
    text += report.table_html(rows, _cols(rows, ("scenario", "route", "variant", "status", "printed_status")))
    if swaps:
        text += ("<h3>Which law accounts for the core misfit (claim B2's variant, DEM top and base)</h3><p>One law "
                 "calibrated at a time, then all: the core relative rms after each step.</p>"
                 + report.table_html(swaps, _cols(swaps, ("scenario", "step", "status"))))
    return title, text


def energy_budget(results: dict[str, Any], out_dir: Path) -> tuple[str, str]:
    title = "DEM energy budget closure"
    rows, missing = [], []
    for sid, e in results["scenarios"].items():
        b = e.get("energy_budget")
        if not b:
            continue
        if b.get("status") == "ok":
            rows.append({"scenario": sid, **{k: v for k, v in b.items() if not isinstance(v, (dict, list))}})
        else:
            missing.append(f"{sid}: {b.get('message')}")
    report.write_table(out_dir, "energy_budget", rows)
    if not rows:
        return title, _missing("energy budget (harness.energy_budget on the DEM profiles with Γ)"
                               + (f" — {missing[0]}" if missing else ""))
    return title, ("<p>Steady balance dQ/dz = s du/dz − Γ integrated over the flow, ∫(s u′ − Γ) dz = Q_t − Q_b, "
                   "and below z_b: Q_b = ∫ (production − Γ) dz from the grid's bottom (<code>base_closes</code>); "
                   "residuals against their propagated statistical errors. <code>slip_work</code> and "
                   "<code>slip_work_minus_base_power</code> here use the w = 1 kernel values s, u at z_b, which are not "
                   "the traction and slip of the base: the relation slip work − base dissipation = Q_b holds for the "
                   "sharp-interface values (section 'The base handed to EKT'), not for these.</p>"
                   + report.table_html(rows, _cols(rows, ("scenario",))))


def top_layer(results: dict[str, Any], out_dir: Path) -> tuple[str, str]:
    title = "Eqs. 36–38 against DEM: the top of the collisional layer"
    rows, missing = [], []
    for sid, e in results["scenarios"].items():
        t = e.get("top_layer")
        if not t:
            continue
        if t.get("status") == "ok":
            rows += [{"scenario": sid, **{k: v for k, v in r.items() if not isinstance(v, (dict, list))}}
                     for r in t.get("rows", [])]
        else:
            missing.append(f"{sid}: {t.get('message')}")
    report.write_table(out_dir, "top_layer", rows)
    if not rows:
        return title, _missing("measured top values (harness.top_layer)" + (f" — {missing[0]}" if missing else ""))
    ladder = [{"scenario": sid, **r} for sid, e in results["scenarios"].items()
              for r in ((e.get("top_layer") or {}).get("ladder") or [])]
    report.write_table(out_dir, "top_ladder", ladder)
    handed = []
    for sid, e in results["scenarios"].items():
        t = e.get("top_layer") or {}
        m, w1 = t.get("measured"), t.get("measured_cg_w1") or {}
        if not m:
            continue
        se, sy = t.get("measured_se") or {}, t.get("measured_sys") or {}
        handed.append({"scenario": sid, "w": t.get("measured_w"), "basis": t.get("measured_basis"),
                       "z_t": m.get("z_t"), "z_t_sys": sy.get("z_t"), "p_t": m.get("p_t"), "nu_t": m.get("nu_t"),
                       "T_t": m.get("T_t"), "s_t": m.get("s_t"), "s_t_se": se.get("s_t"), "s_t_sys": sy.get("s_t"),
                       "Q_t": m.get("Q_t"), "Q_t_se": se.get("Q_t"), "Q_t_sys": sy.get("Q_t"),
                       "z_t_cg_w1": w1.get("z_t"), "nu_t_cg_w1": w1.get("nu_t"), "s_t_cg_w1": w1.get("s_t"),
                       "Q_t_cg_w1": w1.get("Q_t")})
    report.write_table(out_dir, "top_handoff", handed)
    hand = ("<h3>The top handed to the <code>measured</code> closure</h3><p>As at the base, in the sharp-interface "
            "sense (<code>harness.top_layer.sharp_top</code>): the p = 0.039 placement and the values there at the "
            "smallest width, w = 0.1 d, with the change from w = 0.25 d as a systematic error (<code>*_sys</code>); "
            "entries without those widths hand over the w = 1 d values (<code>basis</code> says which). The w = 1 d "
            "values, which the closure took before, are kept beside (<code>*_cg_w1</code>): the wide kernel smears "
            "the free surface upwards, so its z_t lies ~1 d higher and its ν_t is ~0.08 where the narrow widths agree "
            "on ~0.2. The closure uses p_t, s_t and Q_t. Table: top_handoff.csv.</p>"
            + report.table_html(handed, ["scenario", "w", "z_t", "nu_t", "s_t", "s_t_se", "s_t_sys", "Q_t", "Q_t_se",
                                         "Q_t_sys", "z_t_cg_w1", "nu_t_cg_w1", "s_t_cg_w1", "Q_t_cg_w1"])) if handed else ""
    lad = ("<h3>The top values against the CG width, and the balances of the layer above</h3><p>At the p = 0.039 "
           "placement, for each width: the values there, and "
           "what the steady balances of the layer above z_t require: s_t = m_t sin θ, σ_zz,t = m_t cos θ "
           "(m_t = ∫ν dz above z_t), Q_t = −∫(s u′ − Γ) dz above z_t. The top has no boundary interaction, so "
           "the balances hold at every w within the noise; what moves with w is where p = 0.039 lies and the "
           "kernel's smoothing of Q. Table: top_ladder.csv.</p>"
           + report.table_html(ladder, ["scenario", "w", "z_t", "p_t", "s_t", "s_t_over_balance", "szz_t_over_balance",
                                        "Q_t", "Q_t_balance", "Q_t_minus_balance"])) if ladder else ""
    return title, ("<p>Values at each candidate placement of the top (p = 0.039; mean free path = ballistic height; "
                   "ν at a fraction of its core value), and the ratios eqs. 36–38 predict to be 1.</p>"
                   + report.table_html(rows, _cols(rows, ("scenario", "placement"))) + hand + lad)


def dem_boundaries(results: dict[str, Any], out_dir: Path) -> tuple[str, str]:
    """Status of the continuum routes solved with DEM-measured top/base; profiles are in the figures."""
    title = "Continuum routes with DEM-measured boundaries and the full_pressure top"
    rows = []
    for sid, e in results["scenarios"].items():
        for name, r in (e.get("dem_bc_routes") or {}).items():
            core = ((e.get("dem_bc_errors") or {}).get(name) or {}).get("core", {})
            rows.append({"scenario": sid, "variant": name, "status": r.get("status"), "h": r.get("h"),
                         "u_b": r.get("u_b"), "nu_b": r.get("nu_b"),
                         **{f"core rel_rms {f}": (core.get(f) or {}).get("rel_rms") for f in ("nu", "T", "u")},
                         "message": str(r.get("message", ""))[:160]})
    report.write_table(out_dir, "dem_boundaries", rows)
    if not rows:
        return title, _missing("needs DEM profiles (measured base u_b, Q_b) and, for the top, the `measured` top "
                               "closure of the continuum model and harness.top_layer")
    return title, ("<p>On every scene with DEM: BVP and FiPy with the DEM's own base values (u_b, Q_b at z = 1.5 d, "
                   "<code>DEM base</code>), top values (the <code>measured</code> top closure at the p = 0.039 "
                   "placement, <code>DEM top</code>), both, and with the <code>full_pressure</code> top closure; "
                   "drawn on the scenario's profile figure with the DEM.</p>"
                   + report.table_html(rows, list(rows[0].keys()), "status"))


def _read_csv_rows(p: Path) -> list[dict[str, Any]] | None:
    import pandas as pd

    try:
        return pd.read_csv(p).to_dict("records")
    except (OSError, ValueError, pd.errors.EmptyDataError):
        return None


def bvp_vs_fipy_committed(out_dir: Path, results_dir: Path = RESULTS_DIR) -> tuple[str, str]:
    title = "BVP against FiPy, both directions (validation/results/bvp_vs_fipy.csv)"
    p = results_dir / "bvp_vs_fipy.csv"
    rows = _read_csv_rows(p) if p.exists() else None
    if not rows:
        return title, _missing(f"{p.name} (validation/bvp_vs_fipy.py)")
    return title, (f"<p>Source: {html.escape(p.name)}: for every scenario × closure where either route is ok, the "
                   "other route started from that state and from its own default start; max relative difference "
                   "of ν, T, u on a common grid against the tolerance derived from FiPy's grid error.</p>"
                   + report.table_html(rows, list(rows[0].keys()), "status" if "status" in rows[0] else None))


#: The paper's existence claim 1a: steady EKT solutions (e_n, θ) → expected.
PAPER_EXISTENCE = {(0.5, 24): "ok", (0.5, 26): "ok", (0.5, 28): "ok", (0.7, 24): "ok", (0.7, 26): "none",
                   (0.7, 28): "none"}


def existence_committed(out_dir: Path, results_dir: Path = RESULTS_DIR) -> tuple[str, str]:
    """Existence maps per route × closure (existence_<route>_<closure>.csv) beside claim 1a."""
    import pandas as pd

    title = "Existence maps per route and top closure, beside the paper's claim 1a"
    files = sorted(results_dir.glob("existence_*_*.csv"))
    paper = [{"e_n": en, "θ": f"{th}°", "paper (claim 1a)": v} for (en, th), v in PAPER_EXISTENCE.items()]
    body = ("<h3>The paper's claim 1a</h3>" + report.table_html(paper, ["e_n", "θ", "paper (claim 1a)"]))
    if not files:
        return title, body + _missing("existence_<route>_<closure>.csv (validation/bvp_existence.py, "
                                      "validation/bvp_vs_fipy.py)")
    for f in files:
        try:
            df = pd.read_csv(f)
        except (OSError, ValueError, pd.errors.EmptyDataError):
            body += f"<p>{html.escape(f.name)}: unreadable</p>"
            continue
        th = next((c for c in ("theta", "theta_deg") if c in df), None)
        if th is None or "en" not in df or "status" not in df:
            body += f"<h3>{html.escape(f.stem)}</h3>" + report.table_html(df.to_dict("records"), list(df.columns))
            continue
        piv = df.pivot_table(index="en", columns=th, values="status", aggfunc="first")
        rows = [{"e_n": en, **{f"{float(t):g}°": piv.loc[en, t] for t in piv.columns}} for en in piv.index]
        body += (f"<h3>{html.escape(f.stem.replace('existence_', '').replace('_', ', '))}</h3><p>Source: "
                 f"{html.escape(f.name)}.</p>" + report.table_html(rows, list(rows[0].keys())))
    return title, body


def bvp_states(out_dir: Path, path: Path = layout.BVP_STATES) -> tuple[str, str]:
    """Cases with more than one verified steady state (the BVP's top-down scan beside the maps)."""
    title = "More than one steady state: the BVP's top-down scan"
    rows = _read_csv_rows(path) if path.exists() else None
    if not rows:
        return title, _missing(f"{path.name} (validation/bvp_states_map.py)")
    report.write_table(out_dir, "bvp_states", rows)
    count = {v: sum(1 for r in rows if r.get("verdict") == v) for v in
             ("non-unique", "missed", "unique", "none found", "map state not found")}
    many = [r for r in rows if r.get("verdict") == "non-unique"]
    named = "; ".join(f"{r['top']}, e_n = {r['en']:g}, θ = {r['theta']:g}°: h = {str(r['h']).replace(';', ', ')}"
                      for r in many) or "none"
    lead = (f"<p>For each case, shots from the free surface over a grid in ν_t (the one free parameter the top "
            "conditions leave) are integrated down to the base; every sign change of the base energy-flux "
            "residual is bisected and polished by collocation, and only states passing the independent checks "
            f"count (continuum/bvp_states.py). <b>Verdicts</b> of the {len(rows)} cases scanned: "
            + ", ".join(f"{k} {v}" for k, v in count.items() if v)
            + f". <b>More than one verified state</b>: {html.escape(named)}. Where a case has several, the "
            "route's <code>h</code> is one of them and <code>harness solve --route bvp --all-states</code> lists all. \"missed\": the "
            "existence map says no steady state but the scan verifies one; \"map state not found\": the scan "
            "misses the map's state (its bracket is narrower than one grid step). Source: "
            f"{html.escape(path.name)}.</p>")
    cols = ["top", "en", "theta", "map_status", "map_h", "verdict", "n_states", "h", "nu_max", "nu_t", "brackets",
            "polished", "wall_s"]
    return title, lead + report.table_html(rows, cols, "verdict")


def calibrated_existence(out_dir: Path, path: Path = layout.RESULTS_DIR / "existence_calibrated.csv") -> tuple[str, str]:
    """θ_max(e_n) with the printed laws and with the DEM-calibrated laws (validation/calibrated_existence.py)."""
    title = "Existence with the DEM-calibrated laws: θ_max(e_n)"
    rows = _read_csv_rows(path) if path.exists() else None
    if not rows:
        return title, _missing(f"{path.name} (python -m validation.calibrated_existence)")
    report.write_table(out_dir, "existence_calibrated", rows)
    pairs = {}
    for r in rows:
        pairs.setdefault((r["top"], r["en"]), {})[r["laws"]] = r.get("theta_max")
    moved = "; ".join(f"{top}, e_n = {en:g}: {_deg(d.get('printed'))} → {_deg(d.get('calibrated'))}"
                      for (top, en), d in sorted(pairs.items()) if "calibrated" in d) or "none"
    lead = ("<p>The largest inclination with a steady BVP solution (continuation in θ from 2° above the lowest "
            "angle where the committed existence map has a steady state, each solve "
            "started from its neighbour, bisected to 1/16°), with the printed laws and with the laws of "
            "eqs. 21–24 scaled by the factors the DEM's dense cores give at that e_n (the calibrated model "
            "variant; factors <code>k_p</code>, <code>k_s</code>, <code>k_gamma</code>, <code>k_q</code> in the "
            f"table). Printed → calibrated: {html.escape(moved)}. A change here is how far the DEM-calibrated "
            "laws move claim 1a's existence range; <code>limit</code> says what ends the branch. Source: "
            f"{html.escape(path.name)}.</p>")
    single = "; ".join(f"{top}, e_n = {en:g}: " + ", ".join(f"{k[len('calibrated_'):]} only {_deg(v)}"
                                                         for k, v in sorted(d.items()) if k.startswith("calibrated_"))
                       for (top, en), d in sorted(pairs.items()) if any(k.startswith("calibrated_") for k in d))
    if single:
        lead += ("<p>One law calibrated at a time (the others printed), to see which law moves θ_max: "
                 f"{html.escape(single)}.</p>")
    cols = ["top", "en", "laws", "theta_start", "theta_max", "limit", "k_p", "k_s", "k_gamma", "k_q", "solves", "wall_s"]
    return title, lead + report.table_html(rows, cols)


def _deg(v) -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return "none"
    return f"{x:.2f}°" if math.isfinite(x) else "none"


def stability(out_dir: Path, path: Path = STABILITY_JSON, bad_input: Path = BAD_INPUT_DOC) -> tuple[str, str]:
    title = "Numerical stability and bad input"
    rel = os.path.relpath(bad_input.resolve(), Path(out_dir).resolve()) if bad_input.exists() else ""
    link = (f"<p>Bad-input cases tried and their outcomes: <a href='{html.escape(rel)}'>"
            "docs/bad_input.md</a>.</p>" if bad_input.exists() else _missing("docs/bad_input.md"))
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return title, _missing("benchmarks/results/stability.json (benchmarks/bench_stability.py)") + link
    rows = []
    per_route = data.get("routes") if isinstance(data, dict) else None
    if isinstance(per_route, dict):
        for route, r in per_route.items():
            if isinstance(r, dict):
                rows.append({"route": route, **{k: (json.dumps(v) if isinstance(v, (dict, list)) else v)
                                                for k, v in r.items()}})
    elif isinstance(data, list):
        rows = [r for r in data if isinstance(r, dict)]
    report.write_table(out_dir, "stability", rows)
    if not rows:
        return title, "<pre>" + html.escape(json.dumps(data, indent=1)[:4000]) + "</pre>" + link
    return title, ("<p>Hypothesis-sampled parameter sets per route with work budgets: counts by status and reason, "
                   "NaN in ok profiles, tracebacks and hangs (each must be 0). Source: "
                   "benchmarks/results/stability.json.</p>" + report.table_html(rows, _cols(rows, ("route",))) + link)


def harness_overhead(out_dir: Path, path: Path = OVERHEAD_JSON) -> tuple[str, str]:
    """What the harness's segmented run costs against one bare engine process of the same steps
    (`benchmarks/bench_overhead.py`), per engine and benchmark run, newest last."""
    title = "What the harness costs: a segmented run against one bare engine process"
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return title, _missing("benchmarks/results/overhead.json (benchmarks/bench_overhead.py)")
    rows = []
    for r in d.get("runs") or []:
        rows.append({"written": r.get("written"), "engine": r.get("engine"), "fidelity": r.get("fidelity"),
                     "scenario": r.get("scenario"), "segment_t": r.get("segment_t"),
                     "segments": r.get("segments_per_attempt"), "pairs": len(r.get("pairs") or []),
                     "median_overhead": r.get("median_overhead"),
                     "between_segments": r.get("median_between_segments_fraction"),
                     "snapshot_overhead": r.get("median_snapshot_overhead"), "target": r.get("target"),
                     "code": r.get("code_note", ""), "conditions": r.get("conditions", "")})
    report.write_table(out_dir, "harness_overhead", rows)
    return title, ("<p>The same scene and steps run twice side by side, alternating: once as "
                   "<code>harness run</code> (engine segments from checkpoints, snapshots, steady and layering "
                   "checks between segments) and once as one engine process from the same checkpoint without "
                   "snapshots. <code>median_overhead</code>: the harness's wall time over the bare one, minus 1 "
                   "(median of the pairs); <code>between_segments</code>: the part spent outside the engine; "
                   "<code>snapshot_overhead</code>: snapshots on against off in one engine process. Wall-clock "
                   "ratios on a shared 2-core machine; each row is one benchmark run. Source: "
                   "benchmarks/results/overhead.json.</p>" + report.table_html(rows, _cols(rows, ("written", "engine"))))


def mpi_scaling(out_dir: Path, path: Path = MPI_SCALING_JSON) -> tuple[str, str]:
    """The paper's full sidewall scene over MPI ranks (`benchmarks/bench_mpi_scaling.py`): the
    measured strong scaling and the paper-level cost it predicts for N ranks."""
    title = "One scene that outgrows one core: LAMMPS over MPI ranks"
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return title, _missing("benchmarks/results/mpi_scaling.json (benchmarks/bench_mpi_scaling.py)")
    pairs = [{"pair": i, "steps_per_s_1": p["one"]["steps_per_s"], f"steps_per_s_{d['ranks']}": p["many"]["steps_per_s"],
              "speedup": p["speedup"]} for i, p in enumerate(d.get("pairs") or [])]
    pred = [dict(r) for r in (d.get("paper_level_prediction") or {}).get("per_ranks") or []]
    report.write_table(out_dir, "mpi_scaling", pairs)
    report.write_table(out_dir, "mpi_prediction", pred)
    steps = (d.get("paper_level_prediction") or {}).get("steps")
    return title, (f"<p>{html.escape(str(d.get('scenario')))}: {d.get('n_flowing')} flowing spheres over "
                   f"{d.get('n_base')} glued, {d.get('lx'):g} × {d.get('ly'):g} d between sidewalls, "
                   f"{html.escape(str(d.get('fidelity')))} level; LAMMPS {html.escape(str(d.get('lammps_version')))} "
                   f"on {d.get('cpu_count')} cores, its own domain decomposition over MPI ranks. Segments of "
                   f"{d.get('t_simulated'):g} (d/g)<sup>½</sup> from one warm checkpoint, 1 and {d.get('ranks')} ranks "
                   f"alternating: median speed-up {d.get('median_speedup'):.2f}, parallel efficiency "
                   f"{d.get('efficiency'):.2f} (single rank {d['median_steps_per_s']['1']:.0f} steps/s). The "
                   f"prediction for N ranks is Amdahl's law with the serial fraction "
                   f"{d.get('amdahl_serial_fraction'):.2f} implied by that one measurement, a model: a cluster's "
                   f"network and more ranks per node change it. A paper-level run ({steps:,} steps predicted from "
                   "the committed runs' times to steady state and averaging) takes <code>paper_run_h</code> hours "
                   "at the single-rank rate times the predicted speed-up. Measured with the machine otherwise "
                   "idle (the running DEM jobs were paused).</p>"
                   + report.table_html(pairs, _cols(pairs)) + report.table_html(pred, _cols(pred, ("ranks",))))
