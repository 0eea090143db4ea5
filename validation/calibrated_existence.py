"""θ_max(e_n) of EKT with the printed laws and with the DEM-calibrated laws, side by side.

For each top closure (printed, full_pressure) and e_n of the paper, `continuum.continuation.theta_max`
(BVP, from 2° above the lowest θ where the committed existence map has a steady state, each solve started
from its converged neighbour, the bracket bisected to 1/16°) is run on
the paper's model twice: with the printed constitutive laws, and with the DEM-calibrated factors
(k_p, k_s, k_gamma, k_q of eqs. 21–24, the paper scenes' dense-core fit of this e_n, computed
from the committed data set by `validation.stage_calibrated.law_factors_from_dataset`, never read
from a report's output). The
difference is how far the DEM-calibrated laws move claim 1a's existence range. The calibrated
model is a named variant, never the default. Units d = ρ_p = g = 1; θ in degrees.

Resumable: one row per (top, e_n, laws), merged into the table atomically after each under a
lock (several processes may sweep disjoint closures or e_n at once); ``--force`` redoes them.
Writes ``validation/results/existence_calibrated.csv`` and ``.json``.

Usage: ``python -m validation.calibrated_existence [--closures printed,full_pressure] [--en 0.5,0.6,0.7] [--force]``
"""

from __future__ import annotations

import argparse
import csv
import json
import time

from harness import layout

from continuum import continuation
from continuum.fileio import atomic_write_csv, atomic_write_text
from continuum.model import EKTModel

CSV = layout.RESULTS_DIR / "existence_calibrated.csv"
JSON = CSV.with_suffix(".json")
CLOSURES = ("printed", "full_pressure")
EN = (0.5, 0.6, 0.7)
KS = ("k_p", "k_s", "k_gamma", "k_q")
COLUMNS = ("top", "en", "laws", "theta_start", "theta_max", "limit", "bracket_lo", "bracket_hi", *KS, "solves", "wall_s", "message")
#: Continuation settings (the existence maps' resolution is 1°; this bisects further); THETA_START
#: only where the map has no steady state at that e_n.
THETA_START, RESOLUTION = 20.0, 1.0 / 16


def _load() -> dict[tuple[str, float, str], dict]:
    if not CSV.exists():
        return {}
    return {(r["top"], float(r["en"]), r["laws"]): r for r in csv.DictReader(CSV.open())}


def start_theta(top: str, en: float) -> float:
    """2° above the lowest θ at which the committed existence map of ``top`` has a steady state at
    ``en`` (where the branch is known to exist; the printed top's starts only at 29–32°), else
    THETA_START."""
    path = layout.EXISTENCE_DIR / f"existence_bvp_{top}.csv"
    if not path.exists():
        return THETA_START
    ok = [float(r["theta"]) for r in csv.DictReader(path.open())
          if r["status"] == "ok" and abs(float(r["en"]) - en) < 1e-9]
    # 2° inside the branch: the map's lowest steady case can sit on the numerical edge of the
    # fresh starts (full_pressure, e_n 0.5: "ok" at 20° in the map, a fresh solve there diverges
    # while 21° converges); theta_max steps down from a start without a solution by itself
    return min(ok) + 2.0 if ok else THETA_START


#: The law sets of the table: the printed laws, all four calibrated, and one law calibrated at a
#: time (``calibrated_k_p`` …: that factor, the others 1), which splits the move of θ_max by law.
LAWS = ("printed", "calibrated", *(f"calibrated_{k}" for k in KS))


def factors_of(laws: str, factors: dict[str, float]) -> dict[str, float]:
    """The k factors of a law set of `LAWS`.

    >>> factors_of("calibrated_k_s", {"k_p": 1.4, "k_s": 1.7, "k_gamma": 1.0, "k_q": 6.7})
    {'k_p': 1.0, 'k_s': 1.7, 'k_gamma': 1.0, 'k_q': 1.0}
    """
    if laws not in LAWS:
        raise ValueError(f"laws must be one of {list(LAWS)}; got {laws!r}")
    if laws == "printed":
        return {k: 1.0 for k in KS}
    if laws == "calibrated":
        return {k: float(factors[k]) for k in KS}
    only = laws[len("calibrated_"):]
    return {k: (float(factors[k]) if k == only else 1.0) for k in KS}


def one(top: str, en: float, laws: str, factors: dict[str, float]) -> dict:
    ks = factors_of(laws, factors)
    th0 = start_theta(top, en)
    model = EKTModel(en=en, theta_deg=th0, top=top, **ks)
    t0 = time.perf_counter()
    res = continuation.theta_max(model, route="bvp", theta_start=th0, resolution=RESOLUTION)
    br = res.get("bracket") or [None, None]
    return {"top": top, "en": en, "laws": laws, "theta_start": th0, "theta_max": res.get("theta_max"), "limit": res.get("limit"),
            "bracket_lo": br[0], "bracket_hi": br[1], **ks, "solves": len(res.get("trace") or []),
            "wall_s": round(time.perf_counter() - t0, 1), "message": res.get("message")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--closures", default=",".join(CLOSURES))
    ap.add_argument("--en", default=",".join(str(e) for e in EN))
    ap.add_argument("--laws", default="printed,calibrated",
                    help=f"comma-separated law sets of {','.join(LAWS)} (default printed,calibrated)")
    ap.add_argument("--force", action="store_true")
    a = ap.parse_args(argv)
    from .stage_calibrated import law_factors_from_dataset

    factors = law_factors_from_dataset()
    by_en = factors["by_en"]
    rows = _load()
    for top in a.closures.split(","):
        for en in (float(x) for x in a.en.split(",")):
            for laws in a.laws.split(","):
                key = (top, en, laws)
                if key in rows and not a.force:
                    continue
                if laws != "printed" and f"{en:g}" not in by_en:
                    continue
                r = one(top, en, laws, by_en.get(f"{en:g}", {}))
                _save(key, r, factors["source"])
                print(f"{top} e_n={en:g} {laws}: theta_max {r['theta_max']} ({r['limit']}) {r['wall_s']} s", flush=True)
    return 0


def _save(key: tuple[str, float, str], row: dict, source) -> None:
    """Merge one row into the table on disk under a lock, so that several processes may each
    sweep their own closures or e_n into the same files without losing another's rows."""
    import fcntl

    CSV.parent.mkdir(parents=True, exist_ok=True)
    with open(CSV.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        rows = _load()
        rows[key] = row
        ordered = [rows[k] for k in sorted(rows, key=lambda k: (k[0], k[1], LAWS.index(k[2])))]
        atomic_write_csv(CSV, ordered, COLUMNS)
        atomic_write_text(JSON, json.dumps({"rows": ordered, "factors": source, "theta_start": THETA_START,
                                            "resolution": RESOLUTION}, indent=1) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
