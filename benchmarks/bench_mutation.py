"""Mutation score of the formula modules: mutmut (PyPI) plants small errors (a changed constant,
operator, comparison, argument) one at a time and runs the tests that cover the mutated
function; a mutant is *killed* when a test fails. Not part of the test suite: a benchmark.

Modules and the tests run against them (the default suite's files that exercise each module):
see `GROUPS`. Run from the repository root:

    .venv/bin/pip install mutmut && .venv/bin/python benchmarks/bench_mutation.py [--children 2]

It clones the working tree's HEAD into a scratch directory (mutmut rewrites the sources it
mutates there), runs ``mutmut run`` per group and writes ``benchmarks/results/mutation.json``:
per module the mutants, killed, survived, not covered by any selected test ("no tests"), timeouts,
the score killed / (killed + survived + no tests) and the surviving mutants' names (``mutmut show
NAME`` in the scratch clone prints one; ``--keep DIR`` keeps the clones for that).

The sources are HEAD's; each group's test files are copied from the working tree (a test not yet
committed is measured too; a listed file that does not exist yet is skipped). Surviving mutants that
cannot change observable behaviour are listed in `ACCEPTED_EQUIVALENT` with the reason; a run
records those that survived again as ``accepted_equivalent`` (name -> reason) and the score over the
others, ``score_non_equivalent`` = killed / (mutants - accepted equivalents). Each entry carries a
fragment of its mutated line: an entry whose mutant no longer shows that fragment (the module
changed and mutmut renumbered its mutants) is dropped with a warning instead of being accepted.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GROUPS = {
    "continuum/constitutive.py": ["tests/test_constitutive_oracle.py", "tests/test_constitutive.py",
                                  "tests/test_constitutive_mutants.py"],
    "continuum/boundary.py": ["tests/test_richman_oracle.py", "tests/test_boundary.py", "tests/test_boundary_mutants.py"],
    "continuum/top_closures.py": ["tests/test_boundary.py", "tests/test_boundary_mutants.py", "tests/test_cli_foundation.py"],
    "continuum/algebraic.py": ["tests/test_algebraic.py", "tests/test_algebraic_mutants.py"],
    "harness/cg/fields.py": ["tests/test_coarse_grain.py", "tests/test_boundary_values.py", "tests/test_fields_mutants.py"],
    "harness/energy_budget.py": ["tests/test_energy_budget.py", "tests/test_energy_budget_mutants.py"],
    "harness/top_layer.py": ["tests/test_top_layer.py", "tests/test_top_layer_mutants.py"],
    "harness/dem/steady.py": ["tests/test_steady.py", "tests/test_steady_mutants.py"],
}


# Surviving mutants that cannot change what a caller observes, per module: name -> (a fragment of
# the mutated line, the reason). Reviewed by hand against `mutmut show NAME`.
_INF = "float('INF') is float('inf'): the same value"
_NAN = "float('NAN') is float('nan'): the same value"
_EINSUM = "einsum accepts upper-case subscripts: the same contraction"
_ERRSTATE = "no invalid operation on finite (non-overflowing) sums: NaN operands set no flag"
_XY = "the xy component feeds only sk_xy, which no output field reads"
_MOMF64 = ("the moments are float64 arrays (kernel sums, or their time means and block means): asarray without "
           "a dtype keeps them float64")
_RHO1D = ("rho_ is the first row of the stacked moments, one value per grid node (1-D): the maximum over axis -1 "
          "and over all axes is the same number, and a kept length-1 axis broadcasts like the scalar")
_RATIODIV = ("every divisor is rho, NaN where <= EMPTY max(rho) and > 0 elsewhere (max = 0 makes every node NaN): "
             "no division by zero, and NaN operands set no FP flags")
_TAU = ("unreachable branch: tau = n se^2/var0 x dt with var0 > 0 (or 1 sample when var0 = 0) and dt > 0; "
        "tau = 0 would need a blocking level whose block means are all exactly equal while the "
        "detrended series is not constant, which least-squares residuals never give")
_F64 = ("y reaches only functions that convert or promote it to float64 (drift_interval, correlation_time "
        "and _detrended via lstsq / subtraction from float64): integer and float32 input give the same "
        "numbers (tests/test_steady_mutants.py::test_single_precision_series_are_analysed_in_double_precision)")
_EDGE = ("a sample exactly at t[-1] - w (1 + 1e-12) would be needed for > and >= to differ; the 1e-12 margin "
         "keeps window starts off the sample grid (a sample there is a measure-zero coincidence)")
_WTOL = ("accepted, not strictly equivalent: the window is accepted when the window its tau asks for is at most "
         "w (1 + 1e-6); the mutants move that rounding margin by 1e-6 relative or make it strict, which changes "
         "a verdict only when w_need falls within 1e-6 of w")
ACCEPTED_EQUIVALENT: dict[str, dict[str, tuple[str, str]]] = {
    "continuum/algebraic.py": {
        "continuum.algebraic.x_shear_ratio__mutmut_32": (
            'f["f0"] * r > model.L_floor',
            "at f0 r = L_floor both branches give the same r: r_floor = (f3/(f2 f0 r))^1/2 = r when "
            "r^3 = f3/(f2 f0)"),
        "continuum.algebraic.x_nu_full__mutmut_1": (
            "n_scan: int = 401", "n_scan enters only as n_scan // 2, and 401 // 2 == 400 // 2 == 200"),
        "continuum.algebraic.x_nu_full__mutmut_39": (
            "(grid >= 0)", "no scan node is 0: the dilute nodes start at 1e-4 and the dense ones are "
                           "nu_c - offset with 1e-9 <= offset <= max(nu_c - 0.49, 1e-6) < nu_c"),
        "continuum.algebraic.x_nu_full__mutmut_30": (
            "1.000001), 1e-9", "accepted, not strictly equivalent: the widest dense offset 1.000001 instead of "
                               "max(nu_c - 0.49, 1e-6) spreads the same geometric nodes over [1e-9, 1] (nodes "
                               "below 0 are dropped); the densest sign change of s/p - tan(theta) is still "
                               "bracketed (fewer nodes within 1e-6 of nu_c: ~70 instead of 200, still geometric "
                               "to 1e-9) and brentq converges to the same root; no test's root lies closer to "
                               "another sign change than the coarser spacing"),
        "continuum.algebraic.x_nu_full__mutmut_75": (
            "if g[i] == 1:", "for g[i] == 0 the mutant calls brentq on [grid[i], grid[i+1]], which returns "
                             "the end point grid[i] that is an exact root - the same node; g[i] == 1 at the "
                             "last sign change would need s/p to fall by 1 within one scan cell"),
        "continuum.algebraic.x_nu_full__mutmut_87": (
            "xtol=1e-14, ))", "brentq's default rtol (4 eps) is tighter than 1e-13: the same root, at least "
                              "as accurate (within the stated xtol + rtol nu)"),
        "continuum.algebraic.x_profile__mutmut_22": (
            "np.clip(h - z, None, None)", "the clip is a no-op: linspace ends exactly at h and its other "
                                          "points lie below h, so h - z >= 0 already"),
        "continuum.algebraic.x_solve__mutmut_49": (
            "model.nu_c - 1e-6, ))", "the message's max s/p of the full relation is attained at the dilute "
                                     "end, the first sample nu = 1e-3 of any linspace(1e-3, ...) (checked on "
                                     "1290 models: e_n, mu, L_floor, classic KT, nu_f, nu_c); 50 samples give "
                                     "the same printed number"),
        "continuum.algebraic.x_solve__mutmut_53": (
            "model.nu_c - 1e-6, 2001)", "as mutmut_49: the maximum is the first sample, whatever the count"),
    },
    "harness/cg/fields.py": {
        "harness.cg.fields.x__final_fields__mutmut_3": ('np.errstate(divide=None, invalid="ignore")', "the block divides only by 3.0: no division by zero"),
        "harness.cg.fields.x__final_fields__mutmut_4": ('np.errstate(divide="ignore", invalid=None)', _ERRSTATE),
        "harness.cg.fields.x__final_fields__mutmut_5": ('np.errstate(invalid="ignore")', "as mutmut_3"),
        "harness.cg.fields.x__final_fields__mutmut_6": ('np.errstate(divide="ignore", )', _ERRSTATE),
        "harness.cg.fields.x_ratio_fields__mutmut_3": ("np.asarray(m, None)", _MOMF64),
        "harness.cg.fields.x_ratio_fields__mutmut_5": ("np.asarray(m, )", _MOMF64),
        "harness.cg.fields.x_ratio_fields__mutmut_14": ("rho_ >= EMPTY * np.max", "differs only at a node whose mean density is exactly 1e-10 of the maximum, a measure-zero coincidence (cf. the margins of steady.py)"),
        "harness.cg.fields.x_ratio_fields__mutmut_17": ("np.max(rho_, axis=None, keepdims=True)", _RHO1D),
        "harness.cg.fields.x_ratio_fields__mutmut_20": ("np.max(rho_, keepdims=True)", _RHO1D),
        "harness.cg.fields.x_ratio_fields__mutmut_21": ("np.max(rho_, axis=-1, )", _RHO1D),
        "harness.cg.fields.x_ratio_fields__mutmut_24": ("np.max(rho_, axis=-1, keepdims=False)", _RHO1D),
        "harness.cg.fields.x_ratio_fields__mutmut_25": ('np.errstate(divide=None, invalid="ignore")', _RATIODIV),
        "harness.cg.fields.x_ratio_fields__mutmut_26": ('np.errstate(divide="ignore", invalid=None)', _ERRSTATE),
        "harness.cg.fields.x_ratio_fields__mutmut_27": ('np.errstate(invalid="ignore")', _RATIODIV),
        "harness.cg.fields.x_ratio_fields__mutmut_28": ('np.errstate(divide="ignore", )', _ERRSTATE),
        "harness.cg.fields.x__contact_terms__mutmut_5": ("jj = np.where(None, 0, j)", "wall rows get jj = -1 (a valid index, N >= 1); fj still uses `wall`, and jj of a wall row is never read: wall rows are never in `a` or `bnd2`"),
        "harness.cg.fields.x__contact_terms__mutmut_56": ('np.einsum("IJ,IJ->I"', _EINSUM),
        "harness.cg.fields.x__contact_terms__mutmut_89": ('np.einsum("IJ,IJ->I", Fb, ub)', _EINSUM),
        "harness.cg.fields.x__final_fields__mutmut_17": ('np.errstate(divide=None, invalid="ignore")', "no division by zero can occur: every divisor is 3.0 or rho, which is NaN where <= EMPTY max and > 0 elsewhere; NaN operands set no FP flags"),
        "harness.cg.fields.x__final_fields__mutmut_18": ('np.errstate(divide="ignore", invalid=None)', _ERRSTATE),
        "harness.cg.fields.x__final_fields__mutmut_19": ('np.errstate(invalid="ignore")', "as mutmut_17"),
        "harness.cg.fields.x__final_fields__mutmut_20": ('np.errstate(divide="ignore", )', _ERRSTATE),
        "harness.cg.fields.x__local_fields__mutmut_105": ('np.errstate(divide=None, invalid="ignore")', "V and dV divide by np.where(empty, 1.0, rho): 1 or rho > EMPTY max(rho) >= 0 (max = 0 makes every node empty); no division by zero"),
        "harness.cg.fields.x__local_fields__mutmut_106": ('np.errstate(divide="ignore", invalid=None)', _ERRSTATE),
        "harness.cg.fields.x__local_fields__mutmut_107": ('np.errstate(invalid="ignore")', "as mutmut_105"),
        "harness.cg.fields.x__local_fields__mutmut_108": ('np.errstate(divide="ignore", )', _ERRSTATE),
        "harness.cg.fields.x__local_fields__mutmut_124": ("dens[2:5] / np.where(None, 1.0, rho)", "the inner quotient at empty nodes is discarded by the outer np.where(empty, 0.0, ...); divide warnings are silenced by the enclosing errstate"),
        "harness.cg.fields.x__local_fields__mutmut_130": ("dens[2:5] / np.where(empty, 2.0, rho)", "the inner divisor at empty nodes only: discarded by the outer np.where(empty, 0.0, ...)"),
        "harness.cg.fields.x__local_fields__mutmut_143": ('"xy": dens[9]', _XY),
        "harness.cg.fields.x__local_fields__mutmut_165": ('"xy": (1, 1)', _XY),
        "harness.cg.fields.x__local_fields__mutmut_166": ('"xy": (0, 2)', _XY),
        "harness.cg.fields.x__local_fields__mutmut_239": ("(g[1:5] - V * g[0])", "each gradient has 4 rows (dmom): g[1:5] is g[1:4]"),
        "harness.cg.fields.x__local_fields__mutmut_242": ("/ np.where(None, 1.0, rho)) for k, g in grad.items()", "as mutmut_124 for dV: the empty-node quotient is discarded, warnings silenced"),
        "harness.cg.fields.x__local_fields__mutmut_248": ("/ np.where(empty, 2.0, rho)) for k, g in grad.items()", "as mutmut_130 for dV"),
        "harness.cg.fields.x__local_fields__mutmut_360": ("with np.errstate(invalid=None):", "V, sc, pt and dV are finite there: no invalid operation without overflow"),
        "harness.cg.fields.x__local_fields__mutmut_454": ("np.full_like(rho, None)", "full_like of a float array with None fills NaN: the same array"),
        "harness.cg.fields.x__span_nodes__mutmut_18": ("(np.arange(n) - 0.5) * (Ly / n)", "periodic y: the nodes shift by one spacing, the same node set modulo L_y; the image sums make the fields L_y-periodic (measured: rounding, 4e-16)"),
        "harness.cg.fields.x__span_nodes__mutmut_20": ("(np.arange(n) + 1.5) * (Ly / n)", "as mutmut_18"),
        "harness.cg.fields.x__span_nodes__mutmut_48": ("n += (n - 1) % 2", "(n - 1) % 2 == (n + 1) % 2 for every integer n"),
        "harness.cg.fields.x__span_nodes__mutmut_67": ("wts[2:-2:2]", "n is odd here: the even interior indices 2..n-3 are the same with stop n-2 or n-1"),
        "harness.cg.fields.x_boundary_work__mutmut_4": ('float("NAN")', _NAN),
        "harness.cg.fields.x_boundary_work__mutmut_74": ('np.einsum("IJ,IJ->", F, v)', _EINSUM),
        "harness.cg.fields.x_boundary_work__mutmut_9": ("jj = np.where(None, 0, j)", "wall rows get jj = -1 (valid index); fj still uses `wall`; wall rows are never in b2, the only place jj is read"),
        "harness.cg.fields.x_uses_lattice__mutmut_6": ("z.size >= 2 and", "accepted, equal to ~1e-14 not bit for bit: a 2-node increasing grid is uniform and the lattice is exact on it (measured 1.1e-14, the documented agreement of the two paths)"),
        "harness.cg.fields.xǁCGSpecǁ__post_init____mutmut_14": ('float("NAN")', _NAN),
        "harness.cg.fields.x__final_fields__mutmut_10": (">= EMPTY", "accepted, not strictly equivalent: differs only at the exact floating-point tie rho == 1e-10 max(rho) > 0"),
        "harness.cg.fields.x_uses_lattice__mutmut_12": ("<", "accepted, not strictly equivalent: differs only at the exact tie ptp(dz) == 1e-9 dz[0], and then only in the path (direct instead of lattice), whose fields agree to ~1e-14"),
        "harness.cg.fields.x_uses_lattice__mutmut_15": ("dz[1]", "accepted, not strictly equivalent: the two thresholds differ by at most 1e-9 ptp(dz), a window below one ulp of the spacings"),
        "harness.cg.fields.x__span_nodes__mutmut_13": ("max(9,", "accepted, not strictly equivalent: 9 periodic y nodes instead of 8 when L_y < 4 w both meet the documented spacing <= w/2; the fields change by the trapezoid error only (measured 4e-11 in T, 3e-9 in Qz)"),
    },
    "harness/top_layer.py": {
        "harness.top_layer.x__above__mutmut_2": (
            "keep = z >= z_t", "a z_t on a grid node enters twice: one more trapezoid of width 0"),
        "harness.top_layer.x__crossing__mutmut_33": ('return float("NAN")', _NAN),
        "harness.top_layer.x_balance_at__mutmut_21": ('nan = float("NAN")', _NAN),
        "harness.top_layer.x_values_at__mutmut_32": ('out[f"{name}_t_se"] = float("NAN")', _NAN),
        "harness.top_layer.x_values_at__mutmut_206": ('else float("NAN")', _NAN),
    },
    "continuum/constitutive.py": {
        "continuum.constitutive.x_check_nu__mutmut_22": (
            "if (arr.ndim) or True else float(arr)",
            "for a 0-d array, arr[bad] with a 0-d True mask is the 1-element array [arr], so .flat[0] == "
            "float(arr): the same value quoted"),
    },
    "harness/energy_budget.py": {
        "harness.energy_budget.x__col__mutmut_9": (
            "len(np.asarray(prof[\"z\"])), None, float)",
            "np.full(n, None, float) is NaN; every defaulted column (all defaults are 0.0) goes through "
            "nan0, which makes it 0.0 again"),
        "harness.energy_budget.x__col__mutmut_10": (
            "default, None)", "dtype None is inferred from the fill value, 0.0: float64"),
        "harness.energy_budget.x__col__mutmut_13": (
            "default, )", "dtype inferred from the fill value 0.0: float64"),
        "harness.energy_budget.x__integral__mutmut_3": (
            "(z >= lo) & (z < hi)", "an end point on a node enters twice: one more trapezoid of width 0"),
        "harness.energy_budget.x__integral__mutmut_4": (
            "(z > lo) & (z <= hi)", "an end point on a node enters twice: one more trapezoid of width 0"),
        "harness.energy_budget.x_energy_budget__mutmut_45": (
            'getattr(profile, "attrs", None) or {}', "None or {} is {}, as {} or {}"),
        "harness.energy_budget.x_energy_budget__mutmut_56": (
            "np.nan_to_num(a, )", "nan_to_num's default nan is 0.0"),
        "harness.energy_budget.x_energy_budget__mutmut_302": (
            "(res_se > 0) or True", "standard errors are square roots (>= 0); at res_se = 0, |res| <= k 0 "
                                    "holds exactly when res == 0 (finite k)"),
        "harness.energy_budget.x_energy_budget__mutmut_307": (
            "if res_se >= 0 else", "at res_se = 0, |res| <= k 0 holds exactly when res == 0 (finite k)"),
        "harness.energy_budget.x_energy_budget__mutmut_441": (
            "(res_se > 0) or True", "defect model: as mutmut_302"),
        "harness.energy_budget.x_energy_budget__mutmut_446": (
            "if res_se >= 0 else", "defect model: as mutmut_307"),
        "harness.energy_budget.x_energy_budget__mutmut_707": (
            "(bres_se > 0) or True", "base closure: as mutmut_302"),
        "harness.energy_budget.x_energy_budget__mutmut_712": (
            "if bres_se >= 0 else", "base closure: as mutmut_307"),
    },
    "harness/dem/steady.py": {
        "harness.dem.steady.x_drift_interval__mutmut_32": (
            "tb + tb.mean()", "a shifted regressor spans the same column space: the same slope and "
                              "residuals (rounding only)"),
        "harness.dem.steady.x_drift_interval__mutmut_38": (
            "lstsq(A, yb, )", "rcond=None is lstsq's default (numpy >= 2.0)"),
        "harness.dem.steady.x__detrended__mutmut_23": (
            "lstsq(A, y, )", "rcond=None is lstsq's default (numpy >= 2.0)"),
        "harness.dem.steady.x_correlation_time__mutmut_8": ("y = np.asarray(y, None)", _F64),
        "harness.dem.steady.x_correlation_time__mutmut_10": ("y = np.asarray(y, )", _F64),
        "harness.dem.steady.x_steady_verdict__mutmut_88": ("y = np.asarray(y, None)", _F64),
        "harness.dem.steady.x_steady_verdict__mutmut_90": ("y = np.asarray(y, )", _F64),
        "harness.dem.steady.x_window_verdict__mutmut_17": (
            "if len(t) >= 1 else", "len 0 takes the else branch in both; len 1 gives t[-1] - t[0] = 0.0"),
        "harness.dem.steady.x_window_verdict__mutmut_25": (
            '"reason": "XXXX"', "the initial reason is overwritten on every return path"),
        "harness.dem.steady.x_window_verdict__mutmut_75": ('float("INF")', _INF),
        "harness.dem.steady.x__one_series__mutmut_145": ('float("INF")', _INF),
        "harness.dem.steady.x__one_series__mutmut_159": ('float("INF")', _INF),
        "harness.dem.steady.x__one_series__mutmut_170": ('float("INF")', _INF),
        "harness.dem.steady.x__one_series__mutmut_14": (
            "for _ in range(7):", "accepted, not strictly equivalent: the window iteration stops at the first "
                                  "window consistent with its own tau; a 7th round differs from 6 only for a series "
                                  "whose tau estimate has not settled after 6 rounds (none in the tests)"),
        "harness.dem.steady.x__one_series__mutmut_16": (
            "sel = t > t[-1] - w * (1 + 1e-12)", _EDGE),
        "harness.dem.steady.x__one_series__mutmut_48": (
            "sel = t > t[-1] - w * (1 + 1e-12)", _EDGE),
        "harness.dem.steady.x__one_series__mutmut_40": ("if w_need < w * (1 + 1e-6):", _WTOL),
        "harness.dem.steady.x__one_series__mutmut_41": ("w / (1 + 1e-6):", _WTOL),
        "harness.dem.steady.x__one_series__mutmut_42": ("w * (1 - 1e-6):", _WTOL),
        "harness.dem.steady.x__one_series__mutmut_163": ("(tau > 0) or True", _TAU),
        "harness.dem.steady.x__one_series__mutmut_166": ("if tau >= 0 else", _TAU),
        "harness.dem.steady.x__one_series__mutmut_168": ("float(None)}", _TAU),
        "harness.dem.steady.x__one_series__mutmut_169": ('float("XXinfXX")}', _TAU),
    },
}


def run_group(module: str, tests: list[str], children: int, work: Path, mutmut: str) -> dict:
    clone = work / module.replace("/", "_")
    tests = [test for test in tests if (ROOT / test).is_file()]  # a group's file not written yet is skipped
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    # the sources are HEAD's; the group's test files are the working tree's (a test not yet
    # committed is measured too)
    for test in tests:
        shutil.copy2(ROOT / test, clone / test)
    with open(clone / "pyproject.toml", "a") as fh:
        fh.write("\n[tool.mutmut]\n"
                 f"paths_to_mutate = [{json.dumps(module)}]\n"
                 f"tests_dir = {json.dumps(tests)}\n"
                 'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q", "-x", "-m", "not slow"]\n'
                 # the packages whole beside the mutated file (else a partial copy of a package
                 # shadows the installed one and the tests cannot import it)
                 'also_copy = ["harness", "continuum", "validation", "yade_scripts"]\n')
    t0 = time.time()
    subprocess.run([mutmut, "run", "--max-children", str(children)], cwd=clone, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, timeout=4 * 3600)
    wall = time.time() - t0
    out = subprocess.run([mutmut, "results", "--all", "true"], cwd=clone, capture_output=True, text=True).stdout
    status: dict[str, str] = {}
    for line in out.splitlines():
        m = re.match(r"\s*(\S+): (.+)$", line)
        if m:
            status[m.group(1)] = m.group(2).strip()
    counts: dict[str, int] = {}
    for s in status.values():
        counts[s] = counts.get(s, 0) + 1
    killed_total, survived = counts.get("killed", 0), counts.get("survived", 0)
    no_tests, timeout = counts.get("no tests", 0), counts.get("timeout", 0)
    total = len(status)
    survivors = sorted(k for k, v in status.items() if v == "survived")
    accepted = {}
    for name, (fragment, reason) in ACCEPTED_EQUIVALENT.get(module, {}).items():
        if status.get(name) != "survived":
            print(f"  note: accepted-equivalent {name} did not survive ({status.get(name)}); not listed", flush=True)
            continue
        diff = subprocess.run([mutmut, "show", name], cwd=clone, capture_output=True, text=True).stdout
        if not any(fragment in ln for ln in diff.splitlines() if ln.startswith("+")):
            print(f"  warning: {name} no longer shows {fragment!r} (renumbered?); not accepted", flush=True)
            continue
        accepted[name] = reason
    non_eq = total - len(accepted)
    return {"module": module, "tests": tests, "date": datetime.date.today().isoformat(), "mutants": total,
            "killed": killed_total, "survived": survived, "no_tests": no_tests, "timeouts": timeout, "wall_s": wall,
            "score": killed_total / total if total else None,
            "score_covered": killed_total / (killed_total + survived) if killed_total + survived else None,
            "score_non_equivalent": killed_total / non_eq if non_eq else None,
            "survivors": survivors,
            "accepted_equivalent": accepted,
            "not_covered": sorted(k for k, v in status.items() if v == "no tests")}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--children", type=int, default=1)
    ap.add_argument("--only", nargs="*", default=None, help="modules (keys of GROUPS) to run")
    ap.add_argument("--keep", type=Path, default=None,
                    help="keep the scratch clones in this (new or empty) directory, for `mutmut show NAME` "
                         "there (default: a temporary directory, removed at the end)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "mutation.json",
                    help="JSON to update (default benchmarks/results/mutation.json; a scratch file for a trial run)")
    args = ap.parse_args()
    mutmut = shutil.which("mutmut") or str(Path(sys.executable).with_name("mutmut"))
    version = subprocess.run([sys.executable, "-m", "pip", "show", "mutmut"], capture_output=True, text=True).stdout
    version = next((ln.split(":", 1)[1].strip() for ln in version.splitlines() if ln.startswith("Version")), None)
    rows = []
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
    with (contextlib.nullcontext(str(args.keep.resolve())) if args.keep is not None
          else tempfile.TemporaryDirectory(prefix="mutation.")) as tmp:
        for module, tests in GROUPS.items():
            if args.only and module not in args.only:
                continue
            r = run_group(module, tests, args.children, Path(tmp), mutmut)
            print(f"{module:28s} {r['mutants']:4d} mutants: {r['killed']} killed, {r['survived']} survived, "
                  f"{r['no_tests']} not covered, {r['timeouts']} timeouts ({r['wall_s']:.0f} s)", flush=True)
            rows.append(r)
    out = args.out
    old = json.loads(out.read_text()) if out.exists() else {}
    keep = {r["module"]: r for r in old.get("modules", [])}
    keep.update({r["module"]: r for r in rows})
    doc = {"benchmark": "mutation score of the formula modules (mutmut)", "mutmut": version,
           "command": ".venv/bin/python benchmarks/bench_mutation.py --children N",
           "score": "killed / all mutants (not covered and surviving count against it); score_covered: "
                    "killed / (killed + survived); score_non_equivalent: killed / (all mutants - "
                    "accepted_equivalent), accepted_equivalent being the survivors that cannot change "
                    "observable behaviour (name -> reason)"}
    not_measured = {m: why for m, why in old.get("not_measured", {}).items() if m not in {r["module"] for r in rows}}
    if not_measured:
        doc["not_measured"] = not_measured
    doc["modules"] = [keep[m] for m in GROUPS if m in keep]
    from continuum.fileio import atomic_write_text

    atomic_write_text(out, json.dumps(doc, indent=2) + "\n")  # a run cut off leaves the previous file whole


if __name__ == "__main__":
    main()
