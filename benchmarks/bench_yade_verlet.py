"""YADE speed against the collider's Verlet distance (``verletDist``) on the same flowing scene.

Units d = rho_p = g = 1. Scene: ``--scenario`` (default en0.7-th26) at ``--fidelity`` (default
paper: 3680 spheres, k_n = 2e5, dt = t_c/50). The timed runs start from a flowing state: the
latest checkpoint of ``--from-run`` (a YADE run directory of the same scene and level, e.g.
runs/yade/en0.7-th26/paper), else the scene built and run tilted for ``--t-warm`` (d/g)^1/2
(untimed; a young flow, denser in contacts than a steady one). Then each candidate ``verletDist`` (the script's
VERLET_DIST, `yade_scripts.generate`) runs ``--t`` from that same checkpoint. Candidates
alternate (a, b, c, a, b, c, ...; ``--rounds``) because absolute rates drift by +-25 % within
minutes on this shared machine; reported: the median steps/s per candidate and the median of
the per-round ratios to YADE's default -0.5. The collider decides which pairs are checked, not
which touch, so every candidate should end in the default's state up to round-off amplified over
the run: the largest relative difference of the end kinetic energy from the default's is
reported (a candidate that missed contacts would differ by the flow's own fluctuations). Writes
benchmarks/results/yade_verlet.json. Not a test.

    .venv/bin/python benchmarks/bench_yade_verlet.py [--from-run DIR] [--rounds 3] [--t 0.4] [--values -0.5,-0.2,-0.1,-0.05]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from harness import scenarios
from harness.dem import fidelity
from harness.dem.contact import ContactParameters
from harness.dem.yade import YadeEngine

from bench_lammps import one, prepare

OUT = Path(__file__).resolve().parent / "results" / "yade_verlet.json"
DEFAULT = -0.5  # YADE's own default verletDist


def variant(script: Path, value: float) -> Path:
    """A copy of the generated script with VERLET_DIST = value."""
    text, n = re.subn(r"^VERLET_DIST = .*$", f"VERLET_DIST = {value!r}", script.read_text(), flags=re.M)
    if n != 1:
        raise RuntimeError(f"{script}: no single VERLET_DIST line to vary")
    out = script.with_name(f"verlet{value:+.3f}.py")
    out.write_text(text)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="en0.7-th26")
    ap.add_argument("--fidelity", default="paper")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--t", type=float, default=0.4, help="timed simulated time per run, (d/g)^1/2")
    ap.add_argument("--t-warm", type=float, default=4.0,
                    help="untimed tilted run from the loose lattice first, so that the timed part is a dense flow")
    ap.add_argument("--from-run", default=None, help="YADE run directory whose latest checkpoint is the start")
    ap.add_argument("--values", default="-0.5,-0.2,-0.1,-0.05", help="verletDist candidates (comma separated)")
    ap.add_argument("--out", default=str(OUT), help=f"result JSON (default {OUT})")
    a = ap.parse_args()
    values = [float(v) for v in a.values.split(",")]
    if DEFAULT not in values:
        values.insert(0, DEFAULT)
    fid = fidelity.get(a.fidelity)
    sc = fid.apply(scenarios.get(a.scenario))
    c = ContactParameters.from_restitution(sc.en, sc.kn, sc.mu, sc.mu_wall)
    yade = YadeEngine()
    rounds = []
    with tempfile.TemporaryDirectory(prefix="ekt-bench-verlet-") as tmp:
        if a.from_run:
            st = json.loads((Path(a.from_run) / "state.json").read_text())
            d = Path(tmp) / "yade"
            d.mkdir()
            script = d / "script.py"
            yade.write_script(script, sc, fid.name, c)
            ck = d / f"start{yade.checkpoint_suffix}"
            shutil.copyfile(Path(a.from_run) / st["checkpoint"], ck)
            t0 = float(st["t"])
        else:
            script, ck = prepare(yade, sc, fid.name, c, a.t_warm, Path(tmp))
            t0 = a.t_warm
        scripts = {v: variant(script, v) for v in values}
        for k in range(a.rounds):
            row = {}
            for v in values:
                r = one(yade, scripts[v], ck, sc.theta, t0, a.t, sc.n_flowing)
                r["ke_end"] = json.loads((script.parent / "s.json").read_text())["ke"]
                row[repr(v)] = r
                print(f"round {k}: verletDist {v:+.3f}: {r['steps_per_s']:.0f} steps/s ({r['wall_s_total']:.1f} s)",
                      flush=True)
            rounds.append(row)
    med = {repr(v): statistics.median(r[repr(v)]["steps_per_s"] for r in rounds) for v in values}
    ratio = {repr(v): statistics.median(r[repr(v)]["steps_per_s"] / r[repr(DEFAULT)]["steps_per_s"] for r in rounds)
             for v in values}
    ke_diff = max(abs(r[repr(v)]["ke_end"] / r[repr(DEFAULT)]["ke_end"] - 1) for r in rounds for v in values)
    doc = {"scenario": sc.id, "fidelity": fid.name, "n_flowing": sc.n_flowing, "n_base": sc.n_base,
           "kn_mgd": sc.kn, "dt": c.dt, "t_simulated": a.t, "t_warm": None if a.from_run else a.t_warm,
           "start": f"{a.from_run} at t = {t0:.1f}" if a.from_run else f"lattice + {a.t_warm} tilted", "yade_version": yade.version(),
           "values": values, "median_steps_per_s": med, "median_ratio_to_default": ratio,
           "max_rel_ke_end_diff_to_default": ke_diff,
           "note": "timed: one segment per candidate from the same warm checkpoint (process start and checkpoint "
                   "load included); candidates alternate within each round",
           "rounds": rounds, "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print("median speed-up over verletDist -0.5: "
          + ", ".join(f"{v:+.3f}: {ratio[repr(v)]:.2f}x" for v in values) + f"; end KE within {ke_diff:.1e} of the default's; wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
