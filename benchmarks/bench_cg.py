"""Benchmark of the coarse-graining (harness.coarse_grain) on synthetic chute-like snapshots.

Reference case: one snapshot of 3500 flowing + 180 fixed particles on a 20 x 10 d base
with its contacts, onto 400 z-points, all fields; target < 50 ms on this machine. Also measured:
the scaling with the number of particles (contacts grow with it) and of z-points, w = 0.1, the
eq. 17 correction, the (y, z) sidewall mode at the paper's sidewall size, and one snapshot of a
sidewall run's export (our 66 d channel at the export's widths and grids).

The snapshot: flowing spheres (d = 1) on a jittered simple-cubic lattice of spacing 0.98 d
above a random base layer; contacts are 60 % of the lattice bonds (about 2 per particle, roughly
the dense-flow coordination of 4) with random forces, and one contact from every lowest-layer
particle to a base particle. Geometry is valid for the snapshot loader but not a mechanical
equilibrium: cost depends only on counts.

Run:  .venv/bin/python benchmarks/bench_cg.py   (writes benchmarks/results/cg.json)
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from pathlib import Path

# one BLAS thread: the machine has 2 cores shared with other jobs, and oversubscription makes
# wall times meaningless; CPU time is reported next to wall time for the same reason
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from harness.cg import fields as cg_fields  # noqa: E402
from harness.cg.kernels import Lattice, LatticeKernel1D  # noqa: E402
from harness.coarse_grain import CGSpec, coarse_grain_snapshot  # noqa: E402
from harness.snapshot import validate_arrays  # noqa: E402


def synthetic(n_flow: int, lx: float = 20.0, ly: float = 10.0, n_fixed: int | None = None,
              periodic=(True, True, False), seed: int = 0):
    rng = np.random.default_rng(seed)
    a = 0.98
    nx, ny = int(lx / a), int(ly / a)
    nz = int(math.ceil(n_flow / (nx * ny)))
    ijk = np.array(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")).reshape(3, -1).T
    ijk = ijk[np.lexsort((ijk[:, 1], ijk[:, 0], ijk[:, 2]))][:n_flow]
    pos = (ijk + 0.5) * a + rng.uniform(-0.005, 0.005, ijk.shape)
    pos[:, 2] += 0.5
    n_fixed = int(round(180 * lx * ly / 200.0)) if n_fixed is None else n_fixed
    base = np.column_stack([rng.uniform(0, lx, n_fixed), rng.uniform(0, ly, n_fixed), np.full(n_fixed, 0.5)])
    index = {tuple(v): k for k, v in enumerate(ijk)}
    i1, i2, shift = [], [], []
    for k, v in enumerate(ijk):
        for d in ((1, 0, 0), (0, 1, 0), (0, 0, 1)):
            w = (v + d)
            wrap = np.zeros(3)
            if periodic[0] and w[0] == nx:
                w[0], wrap[0] = 0, nx * a
            if periodic[1] and w[1] == ny:
                w[1], wrap[1] = 0, ny * a
            j = index.get(tuple(w))
            if j is not None and rng.uniform() < 0.6:
                i1.append(k)
                i2.append(j)
                shift.append(wrap)
    i1, i2, shift = np.array(i1), np.array(i2), np.array(shift).reshape(-1, 3)
    box_x, box_y = nx * a, ny * a
    n = n_flow + n_fixed
    allpos = np.vstack([pos, base])
    # lowest layer: one contact each with the nearest base sphere, contact point on the flowing sphere
    low = np.flatnonzero(ijk[:, 2] == 0)
    nb = n_flow + rng.integers(0, n_fixed, low.size)
    cp_low = pos[low] - [0, 0, 0.45]
    other = allpos[i2] + shift
    cp = np.vstack([0.5 * (pos[i1] + other), cp_low])
    id1 = np.concatenate([i1, low])
    id2 = np.concatenate([i2, nb])
    shift = np.vstack([shift, allpos[low] - [0, 0, 0.95] - allpos[nb]])  # image of the base sphere below
    k = id1.size
    arrays = dict(time=0.0, box=np.array([box_x, box_y, 60.0]), periodic=np.array(periodic), pos=allpos,
                  vel=np.column_stack([0.1 * allpos[:, 2], np.zeros(n), np.zeros(n)]) + rng.normal(0, 0.3, (n, 3)),
                  omega=np.zeros((n, 3)), radius=np.full(n, 0.5), mass=np.full(n, math.pi / 6),
                  fixed=np.r_[np.zeros(n_flow, bool), np.ones(n_fixed, bool)],
                  id1=id1, id2=id2, force=rng.normal(0, 1, (k, 3)), contact_point=cp, shift=shift)
    arrays["vel"][n_flow:] = 0.0
    return validate_arrays(arrays, f"synthetic({n_flow})")


CPU: list = []


def best_of(fn, repeat: int = 7) -> tuple[float, float]:
    """(best, median) wall seconds; the best CPU seconds of the same calls go to CPU[-1]."""
    fn()  # warm-up
    ts, cs = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        ts.append(time.perf_counter() - t)
        cs.append(time.process_time() - c)
    CPU.append(float(np.min(cs)))
    return float(np.min(ts)), float(np.median(ts))


def main() -> None:
    out: dict = {"machine": {"python": platform.python_version(), "numpy": np.__version__,
                             "cpus": os.cpu_count(), "note": "2 shared cores; best and median of 7"}}
    out["machine"]["loadavg_start"] = [round(x, 2) for x in os.getloadavg()]
    snap = synthetic(3500)
    z = np.linspace(0.0, 22.0, 400)
    t = time.perf_counter()
    lat = Lattice(z, 1.0)
    coarse_grain_snapshot(snap, CGSpec(w=1.0, points=400), z, lat)
    first = time.perf_counter() - t  # includes building the lattice table for (grid, w)
    t_best, t_med = best_of(lambda: coarse_grain_snapshot(snap, CGSpec(w=1.0, points=400), z, lat))
    ref = {"n_flowing": snap.n_flowing, "n_fixed": int(snap.fixed.sum()), "n_contacts": snap.n_contacts,
           "points": 400, "w": 1.0, "best_ms": round(1e3 * t_best, 2), "median_ms": round(1e3 * t_med, 2),
           "cpu_best_ms": round(1e3 * CPU[-1], 2), "first_call_ms": round(1e3 * first, 2), "target_ms": 50.0}
    lat01 = Lattice(z, 0.1)
    for label, spec in (("direct", CGSpec(w=1.0, method="direct")), ("w0.1", CGSpec(w=0.1, points=400)),
                        ("w0.1_direct", CGSpec(w=0.1, method="direct")),
                        ("correct_scale", CGSpec(w=1.0, correct_scale=True))):
        b, m = best_of(lambda: coarse_grain_snapshot(snap, spec, z, lat01 if spec.w == 0.1 else lat))
        ref[f"{label}_best_ms"] = round(1e3 * b, 2)
        ref[f"{label}_median_ms"] = round(1e3 * m, 2)
        ref[f"{label}_cpu_best_ms"] = round(1e3 * CPU[-1], 2)
    out["reference"] = ref
    print(f"reference: {ref}")

    # Gamma's share: the kernel sums with and without its point sources (paired, interleaved)
    kern = LatticeKernel1D(snap, z, 1.0, lat)
    flow = ~snap.fixed
    u = snap.vel
    p0, p1, F, cv, pair, x_pt, c_pt = cg_fields._contact_terms(snap, u)
    b_ = p0 - p1
    coef = np.column_stack([F[:, 0] * b_[:, 0], F[:, 1] * b_[:, 1], F[:, 2] * b_[:, 2], F[:, 0] * b_[:, 2],
                            F[:, 1] * b_[:, 2], (F * cv).sum(1) * b_[:, 2]])
    mom = np.ones((int(flow.sum()), 12))
    mom_g = np.ones((int(flow.sum()), 13))  # + the pair loss per particle
    dmom = np.ones((int(flow.sum()), 4))
    pos = snap.pos[flow]
    without, with_g = [], []
    for _ in range(9):
        for lst, mm, pts in ((without, mom, None), (with_g, mom_g, (x_pt, c_pt))):
            t = time.process_time()
            kern.evaluate(pos, mm, dmom, (p0, p1, coef), pts)
            lst.append(time.process_time() - t)
    b, _m = best_of(lambda: cg_fields._contact_terms(snap, u))
    out["gamma_cost"] = {"point_sources": int(x_pt.shape[0]), "kernel_sums_cpu_best_ms": round(1e3 * min(without), 2),
                         "kernel_sums_with_gamma_cpu_best_ms": round(1e3 * min(with_g), 2),
                         "contact_terms_cpu_best_ms": round(1e3 * CPU[-1], 2),
                         "note": "CPU ms, best of 9 interleaved pairs; contact_terms builds segments and Gamma's sources"}
    print(f"gamma: {out['gamma_cost']}")

    rows = []
    for n in (875, 1750, 3500, 7000, 14000):
        lx = 20.0 * math.sqrt(n / 3500.0)
        s = synthetic(n, lx=lx, ly=lx / 2)
        b, m = best_of(lambda: coarse_grain_snapshot(s, CGSpec(w=1.0), z, lat), repeat=5)
        rows.append({"n_flowing": n, "n_contacts": s.n_contacts, "points": 400, "best_ms": round(1e3 * b, 2),
                     "cpu_best_ms": round(1e3 * CPU[-1], 2)})
        print(rows[-1])
    out["scaling_particles"] = rows
    rows = []
    for p in (100, 200, 400, 800, 1600):
        zp = np.linspace(0.0, 22.0, p)
        lp = Lattice(zp, 1.0)  # built once per grid, as the time averaging does
        b, m = best_of(lambda: coarse_grain_snapshot(snap, CGSpec(w=1.0, points=p), zp, lp), repeat=5)
        rows.append({"n_flowing": 3500, "points": p, "best_ms": round(1e3 * b, 2),
                     "cpu_best_ms": round(1e3 * CPU[-1], 2)})
        print(rows[-1])
    out["scaling_points"] = rows

    # sidewall (y, z) mode at the paper's size: 27500 flowing on 30 x 66 d, 100 z-points; the
    # spanwise average uses Simpson nodes every w/2 between the 2 d wall bands
    sw = synthetic(27500, lx=30.0, ly=66.0, periodic=(True, False, False))
    zs = np.linspace(0.0, 16.0, 100)
    rows = []
    for w in (1.0, 0.5):
        b, m = best_of(lambda: coarse_grain_snapshot(sw, CGSpec(axis="yz", w=w), zs), repeat=2)
        rows.append({"n_flowing": sw.n_flowing, "n_fixed": int(sw.fixed.sum()), "n_contacts": sw.n_contacts,
                     "box_xy": [30.0, 66.0], "points": 100, "w": w, "best_ms": round(1e3 * b, 2),
                     "cpu_best_ms": round(1e3 * CPU[-1], 2)})
        print(rows[-1])
    out["yz_mode"] = rows

    # the export of a sidewall run (validation.dataset): the 66 d channel of our variants
    # (9662 flowing on 10 x 66 d) at the export's widths and grids: w = 1 (eq. 17) on 400 points,
    # w = 0.1 on a 0.05 d grid over the flow (z 0-17, 341 points); Simpson nodes every w/2 spanwise
    ex = synthetic(9662, lx=10.0, ly=66.0, periodic=(True, False, False))
    rows = []
    for w, zs, correct in ((1.0, np.linspace(-8.0, 25.0, 400), True), (0.1, np.linspace(0.0, 17.0, 341), False)):
        b, m = best_of(lambda: coarse_grain_snapshot(ex, CGSpec(axis="yz", w=w, correct_scale=correct), zs), repeat=2)
        rows.append({"n_flowing": ex.n_flowing, "n_contacts": ex.n_contacts, "box_xy": [10.0, 66.0],
                     "points": int(zs.size), "w": w, "correct_scale": correct, "best_ms": round(1e3 * b, 2),
                     "cpu_best_ms": round(1e3 * CPU[-1], 2)})
        print(rows[-1])
    out["yz_export"] = rows
    out["machine"]["loadavg_end"] = [round(x, 2) for x in os.getloadavg()]
    path = Path(__file__).resolve().parent / "results" / "cg.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(out, indent=2))
    os.replace(tmp, path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
