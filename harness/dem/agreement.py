"""Engine-agreement and cost tables for paired runs of the same scene (YADE vs LAMMPS).

Units d = rho_p = g = 1. Engine-neutral: it only reads coarse-grained profiles and run results.

Agreement: for each quantity q of {core nu, core u, core T, u_b, Q_b}, the difference (A, B = the
two engine names in alphabetical order, e.g. lammps - yade) q_A - q_B relative to the combined
statistical error sigma = sqrt(se_A^2 + se_B^2), where the se are the standard errors of the
time means (``*_se`` columns of the coarse-grained profiles). The flow height h and the core
are those of `harness.dem.regions` (h where nu falls to half its core value, the core between
3 d layers at the base and the top); a core value is the mean over the core points and its se
the largest se there (conservative: neighbouring points are correlated through the kernel).
u_b and Q_b are the profiles at z_b = 1.5 (eqs. 39-40), linearly interpolated. The flow height's
se is the level-crossing error se_nu(h) / |dnu/dz(h)| with the grid's resolution dz/sqrt(12)
added in quadrature (h is a grid point). ``agree`` is |difference| <= 3 sigma.
"""

from __future__ import annotations

import math

import numpy as np

from .regions import Z_B, core_mask, free_surface

QUANTITIES = (("nu_core", "nu"), ("u_core", "vx"), ("T_core", "T"), ("u_b", "vx"), ("Q_b", "Qz"))


def _value(frame, col: str, name: str, h: float) -> tuple[float, float]:
    z = np.asarray(frame["z"], float)
    v = np.asarray(frame[col], float)
    se = np.asarray(frame[f"{col}_se"], float) if f"{col}_se" in frame else np.full_like(v, np.nan)
    if name.endswith("_core"):
        m = core_mask(z, h)
        if not m.any():
            return math.nan, math.nan
        return float(np.mean(v[m])), float(np.max(se[m]))
    return float(np.interp(Z_B, z, v)), float(np.interp(Z_B, z, se))


def _height_se(frame, h: float) -> float:
    z = np.asarray(frame["z"], float)
    nu = np.asarray(frame["nu"], float)
    if not math.isfinite(h) or "nu_se" not in frame or z.size < 3:
        return math.nan
    i = int(np.argmin(np.abs(z - h)))
    lo, hi = max(i - 1, 0), min(i + 1, z.size - 1)
    slope = (nu[hi] - nu[lo]) / (z[hi] - z[lo])
    se_nu = float(np.asarray(frame["nu_se"], float)[i])
    dz = float(np.median(np.diff(z)))
    return math.hypot(se_nu / abs(slope), dz / math.sqrt(12.0)) if slope != 0 else math.inf


def profile_quantities(frame, h: float | None = None) -> dict[str, tuple[float, float]]:
    """{quantity: (value, se)} of one profile: h and the `QUANTITIES` as defined in the module
    docstring; ``h`` defaults to the profile's `regions.free_surface`."""
    if h is None:
        h = free_surface(np.asarray(frame["z"], float), np.asarray(frame["nu"], float))
    out = {name: _value(frame, col, name, h) for name, col in QUANTITIES}
    out["h"] = (h, _height_se(frame, h))
    return out


def agreement_table(frames: dict, heights: dict | None = None, n_sigma: float = 3.0) -> list[dict]:
    """Rows {quantity, <engine>: value, <engine>_se, difference, sigma, z, agree} for two engines.

    ``frames``: {engine: profile DataFrame with z, nu and the other FIELDS columns plus ``*_se``};
    ``heights``: {engine: flow height h}; by default each frame's `regions.free_surface`."""
    if len(frames) != 2:
        raise ValueError(f"agreement_table compares exactly two engines; got {sorted(frames)}")
    a, b = sorted(frames)
    qa, qb = (profile_quantities(frames[e], (heights or {}).get(e)) for e in (a, b))
    rows = []
    for name in [q for q, _ in QUANTITIES] + ["h"]:
        (va, sa), (vb, sb) = qa[name], qb[name]
        diff = va - vb
        sig = math.hypot(sa, sb)
        z = diff / sig if sig > 0 else math.inf if diff else 0.0
        rows.append({"quantity": name, a: va, f"{a}_se": sa, b: vb, f"{b}_se": sb, "difference": diff,
                     "sigma": sig, "z": z, "agree": bool(abs(z) <= n_sigma) if math.isfinite(sig) else None})
    return rows


def cost_table(results: dict) -> list[dict]:
    """Rows {engine, steps, wall_s, steps_per_s, ranks, avg_steps_per_s, avg_segments} from run
    results (`RunResult.to_dict()` or the status.json of a run, with ``ranks`` and ``segments``
    from its provenance where known) of paired runs.

    ``steps_per_s`` is the run's total, over whatever the machine ran beside it and any thread
    count the run was resumed with; ``avg_steps_per_s`` is the median rate of the averaging
    segments (the steady flow, the same state for both engines) run with ``ranks`` threads or MPI
    ranks. A run whose segments record no thread count (recorded since December 2026, or read back
    from its run log) is assumed to have run them all with its provenance's ``ranks``; a segment
    whose count is unknown (None) is left out when others are known."""
    rows = []
    for eng, r in sorted(results.items()):
        ranks = r.get("ranks") or 1
        segs = [s for s in (r.get("segments") or []) if s.get("phase") == "average" and s.get("steps_per_s")]
        if any(s.get("threads") is not None for s in segs):
            segs = [s for s in segs if s.get("threads") == ranks]
        rates = [float(s["steps_per_s"]) for s in segs]
        rows.append({"engine": eng, "steps": r.get("steps"), "wall_s": r.get("wall_s"),
                     "steps_per_s": r.get("steps_per_s"), "ranks": ranks,
                     "avg_steps_per_s": float(np.median(rates)) if rates else None, "avg_segments": len(rates)})
    return rows
