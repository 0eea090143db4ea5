"""Quick slab profiles of ν, u, T from snapshots, for the lifecycle's stopping rule.

Units d = ρ_p = g = 1. These are coarse (slabs of width ``dz``, sphere–slab intersection volumes
as weights) and serve only to decide when averaging may stop and to compare fidelity levels;
the coarse-graining of the validation (eqs. 5–17) lives elsewhere.

ν(z) = Σ_i V_i∩slab / (A dz) over all spheres; u(z) and T(z) = ⟨|v − u|²⟩/3 are weighted by the
same volumes over the flowing spheres. Between flat sidewalls (y not periodic) the mean velocity
varies across the channel, so the fluctuation is taken about the mean of the sphere's spanwise
bin (``dy`` = 2 d wide) in its slab, not about the slab's spanwise mean (which would count the
spanwise shear as temperature); each bin's weighted variance is divided by 1 − Σw²/(Σw)² (the
bias of a variance about a mean estimated from the same few spheres), and spheres centred within
`harness.snapshot.WALL_BAND` of a wall are left out (the coarse-graining leaves out its
measurement points there).
The flow height h and the *core* are those of
`harness.dem.regions` (h where the time-averaged ν falls to half its core value; the core
between 3 d layers at the base and the top), so the stopping rule measures what the comparison
uses. u_b is u in the slab at z_b = 1.5. (``h_com`` = 2⟨z⟩ − 1, the height of a uniform layer
above the base tops with the same centre of mass, is kept as a diagnostic.)
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from harness.snapshot import WALL_BAND, Snapshot, interior_y, load_snapshot

from .regions import Z_B, core_mask, free_surface


def _cap_integral(s: np.ndarray, r: np.ndarray) -> np.ndarray:
    """∫ π (r² − s²) ds from −r to s (s clipped to [−r, r])."""
    s = np.clip(s, -r, r)
    return np.pi * (r * r * (s + r) - (s**3 + r**3) / 3.0)


#: Width (d) of the spanwise bins whose mean velocity a sidewall run's fluctuations are taken about.
SPANWISE_BIN = 2.0
#: What the slab T is measured about (kept with the statistics; older runs' sidewall T was about
#: the slab's spanwise mean and included the spanwise shear).
T_ABOUT_SPANWISE_BINS = "u(y, z): 2 d spanwise bins, 2 d wall bands left out"


def slab_profiles(snap: Snapshot, dz: float = 1.0, zmax: float = 40.0, dy: float = SPANWISE_BIN,
                  wall_band: float = WALL_BAND) -> dict[str, np.ndarray]:
    """Slab ν, u, T (see the module docstring) of one snapshot: {z (slab centres), nu, u, T, h (the
    centre-of-mass height), walls (True between sidewalls)}. NaN where a slab holds no flowing sphere."""
    pos, vel, rad = snap.pos, snap.vel, snap.radius
    fixed = snap.fixed.astype(bool)
    box = snap.box
    walls = not bool(snap.periodic[1])
    if walls:
        lo, hi = interior_y(snap, wall_band)
        keep = (pos[:, 1] >= lo) & (pos[:, 1] <= hi)
        area = float(box[0]) * (hi - lo)
    else:
        keep = np.ones(len(pos), bool)
        area = float(box[0] * box[1])
    edges = np.arange(0.0, zmax + dz, dz)
    z = pos[keep, 2][:, None]
    r = rad[keep, None]
    w = _cap_integral(edges[None, 1:] - z, r) - _cap_integral(edges[None, :-1] - z, r)  # (N, nbins)
    nu = w.sum(0) / (area * dz)
    flow = ~fixed[keep]
    wf = w[flow]
    vf = vel[keep][flow]
    m = wf.sum(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = (wf * vf[:, 0:1]).sum(0) / m
        if not walls:
            mean_v = (wf[:, :, None] * vf[:, None, :]).sum(0) / m[:, None]
            dv2 = ((vf[:, None, :] - mean_v[None, :, :]) ** 2).sum(-1)
            T = (wf * dv2).sum(0) / m / 3.0
        else:
            nby = max(1, int(round((hi - lo) / dy)))
            ybin = np.clip(((pos[keep, 1][flow] - lo) / (hi - lo) * nby).astype(int), 0, nby - 1)
            acc = np.zeros_like(m)
            for j in range(nby):
                wj, vj = wf[ybin == j], vf[ybin == j]
                mj = wj.sum(0)
                mean_v = (wj[:, :, None] * vj[:, None, :]).sum(0) / mj[:, None]
                var = (wj * ((vj[:, None, :] - mean_v[None, :, :]) ** 2).sum(-1)).sum(0) / mj
                keep_bias = 1.0 - (wj * wj).sum(0) / (mj * mj)  # 0 for a bin of one sphere: no estimate
                acc += np.where((mj > 0) & (keep_bias > 0), mj * var / keep_bias, 0.0)
            T = acc / m / 3.0
    zc = 0.5 * (edges[1:] + edges[:-1])
    h = 2.0 * float(pos[~fixed, 2].mean()) - 1.0
    return {"z": zc, "nu": nu, "u": u, "T": T, "h": h, "walls": walls, "t": float(snap.time)}


#: Slab profiles of snapshot files already read, by (path, mtime, size, dz): the stopping rule
#: reads the whole window after every segment, and a long run's window holds hundreds of files
#: (6 s for 186 paper-level snapshots) of which one or two are new. A rewritten file has a new key.
_SLAB_CACHE: dict[tuple, dict] = {}
_SLAB_CACHE_MAX = 4096


def _cached_slab_profiles(path: Path, dz: float) -> dict:
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size, float(dz))
    got = _SLAB_CACHE.get(key)
    if got is None:
        got = slab_profiles(load_snapshot(path), dz)
        if len(_SLAB_CACHE) >= _SLAB_CACHE_MAX:
            _SLAB_CACHE.clear()
        _SLAB_CACHE[key] = got
    return got


def slab_stats(paths: list[Path], dz: float = 1.0) -> dict:
    """Time means and standard errors (`harness.time_mean.mean_standard_error`, which accounts for the
    correlation between snapshots) of the slab ν, u, T over the snapshot files ``paths``, as
    plain lists (JSON-able: a chunk keeps them, `harness.dem.chunks`). Slabs with no flowing
    sphere in a snapshot are NaN there and left out of that slab's mean."""
    from ..time_mean import mean_standard_error

    profs = [_cached_slab_profiles(Path(p), dz) for p in paths]
    out: dict = {"z": profs[0]["z"].tolist(), "n": len(profs),
                 "h_com": float(np.mean([p["h"] for p in profs]))}
    if profs[0]["walls"]:
        out["T_about"] = T_ABOUT_SPANWISE_BINS
    for k in ("nu", "u", "T"):
        x = np.array([p[k] for p in profs])
        with warnings.catch_warnings():  # slabs above the flow hold no flowing sphere: NaN there
            warnings.simplefilter("ignore", RuntimeWarning)
            out[k] = np.nanmean(x, axis=0).tolist()
        out[f"{k}_se"] = np.asarray(mean_standard_error(np.nan_to_num(x)), float).tolist()
    return out


#: Fields of a slab series (`slab_series`): per snapshot, per slab.
SERIES_FIELDS = ("nu", "u", "T")


def slab_series(paths: list[Path], dz: float = 1.0) -> dict[str, np.ndarray]:
    """The slab ν, u, T of every snapshot file in ``paths`` (in that order) as float32 arrays
    [snapshot, slab], with the snapshots' times ``t`` and centre-of-mass heights ``h_com`` and the slab
    centres ``z``: what a window's time means are made of, so that their errors can be estimated again
    (another estimator, a correlation time) once the snapshots are gone. ~100 kB for 250 snapshots."""
    profs = [_cached_slab_profiles(Path(p), dz) for p in paths]
    out = {"z": np.asarray(profs[0]["z"], float), "t": np.array([p["t"] for p in profs], float),
           "h_com": np.array([p["h"] for p in profs], float)}
    for k in SERIES_FIELDS:
        out[k] = np.array([p[k] for p in profs], np.float32)
    return out


def join_series(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Consecutive slab series of one window (same slabs) as one."""
    if any(len(p["z"]) != len(parts[0]["z"]) or not np.allclose(p["z"], parts[0]["z"]) for p in parts):
        raise ValueError("slab series on different slabs cannot be joined")
    out = {"z": parts[0]["z"]}
    for k in ("t", "h_com", *SERIES_FIELDS):
        out[k] = np.concatenate([p[k] for p in parts])
    return out


def core_series(series: dict[str, np.ndarray]) -> dict:
    """Per-snapshot core means of ν, u, T (the core under h from the series' time-averaged ν, as in
    `summarize`) and, for each, the blocking estimate of its time mean's error
    (`harness.time_mean.blocking`): {"t", "<k>": series, "<k>_se", "<k>_tau" ((d/g)^½),
    "<k>_converged" (whether blocking found its plateau; where not, the error is that of its largest
    blocks, biased low when the series' correlation time is a sizeable fraction of the window)}."""
    from ..time_mean import blocking

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        nu_mean = np.nanmean(np.asarray(series["nu"], float), axis=0)
    z = np.asarray(series["z"], float)
    core = core_mask(z, free_surface(z, nu_mean))
    t = np.asarray(series["t"], float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else float("nan")
    out: dict = {"t": t}
    for k in SERIES_FIELDS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            y = np.nanmean(np.asarray(series[k], float)[:, core], axis=1) if core.any() else np.full(len(t), np.nan)
        out[k] = y
        if len(y) >= 4 and np.all(np.isfinite(y)):
            b = blocking(y)
            out[f"{k}_se"], out[f"{k}_tau"], out[f"{k}_converged"] = float(b.se), float(b.tau) * dt, bool(b.converged)
        else:
            out[f"{k}_se"] = out[f"{k}_tau"] = float("nan")
            out[f"{k}_converged"] = None
    return out


def combine(parts: list[dict]) -> dict:
    """`slab_stats` of consecutive, independent parts of one window as one: means weighted by
    their snapshot counts (a NaN part is left out of a slab's mean), standard errors
    sqrt(sum (n_i se_i)^2) / N (independent partial means; `harness.dem.chunks`)."""
    if len(parts) == 1:
        return parts[0]
    z = parts[0]["z"]
    for p in parts[1:]:
        if not np.allclose(p["z"], z):
            raise ValueError("slab statistics on different z grids cannot be combined")
    n = np.array([p["n"] for p in parts], float)
    out: dict = {"z": z, "n": int(n.sum()), "h_com": float(np.dot(n, [p["h_com"] for p in parts]) / n.sum())}
    about = {p.get("T_about") for p in parts}
    if about != {None}:  # parts measured about different means: say so (a chunk of an older version)
        out["T_about"] = about.pop() if len(about) == 1 else "mixed: " + "; ".join(sorted(map(str, about)))
    for k in ("nu", "u", "T"):
        m = np.array([p[k] for p in parts], float)
        se = np.array([p[f"{k}_se"] for p in parts], float)
        w = np.where(np.isfinite(m), n[:, None], 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[k] = (np.nansum(w * m, 0) / w.sum(0)).tolist()
        out[f"{k}_se"] = (np.sqrt(((n[:, None] * se) ** 2).sum(0)) / n.sum()).tolist()
    return out


def summarize(stats: dict) -> dict:
    """Profiles, core values (the core of `regions.core_mask` under h from the time-averaged ν),
    their relative standard errors and u_b, from `slab_stats` (or `combine`)."""
    out: dict = {"z": np.asarray(stats["z"], float), "n_snapshots": int(stats["n"]), "h_com": stats["h_com"]}
    if stats.get("T_about"):
        out["T_about"] = stats["T_about"]
    worst = 0.0
    core = None
    for k in ("nu", "u", "T"):
        mean, se = np.asarray(stats[k], float), np.asarray(stats[f"{k}_se"], float)
        out[k] = mean
        out[f"{k}_se"] = se
        if core is None:  # from the time-averaged nu, the first field
            out["h"] = free_surface(out["z"], mean)
            core = out["core"] = core_mask(out["z"], out["h"])
        if core.any():
            rel = np.max(se[core] / np.maximum(np.abs(mean[core]), 1e-12))
            out[f"{k}_core"] = float(np.mean(mean[core]))
            out[f"{k}_core_relse"] = float(rel)
            worst = max(worst, float(rel))
        else:
            out[f"{k}_core"] = float("nan")
            out[f"{k}_core_relse"] = float("inf")
            worst = float("inf")
    ib = int(np.searchsorted(out["z"] + 0.5 * (out["z"][1] - out["z"][0]), Z_B))
    out["u_b"] = float(out["u"][ib])
    out["max_core_relse"] = worst
    return out


def averaged(paths: list[Path], dz: float = 1.0) -> dict:
    """Time-averaged slab profiles with standard errors, core values and u_b (`summarize` of
    `slab_stats`)."""
    return summarize(slab_stats(paths, dz))


def base_edge_gap(snap: Snapshot) -> float:
    """Mean edge-to-edge gap (d) between neighbouring glued spheres of a snapshot
    (`harness.base_layer.mean_edge_gap`: Delaunay neighbours, periodic images included).
    Compare with the scenario's ``edge_gap`` (the paper's 0.4 d for sin ψ = (d + l)/(2d))."""
    from harness import base_layer

    fixed = snap.fixed.astype(bool)
    return base_layer.mean_edge_gap(snap.pos[fixed, :2], snap.radius[fixed], (float(snap.box[0]), float(snap.box[1])),
                                    (bool(snap.periodic[0]), bool(snap.periodic[1])))
