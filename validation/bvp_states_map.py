"""Where steady EKT has more than one verified state: the top-down scan over the existence grid.

For each top closure and case (e_n, θ) of the committed existence maps
(``existence_bvp_<closure>.csv``, `validation.bvp_existence`), `continuum.bvp_states.scan_states`
searches every verified steady state by shots from the free surface; the row records them
beside the map's own verdict and h. A case is **non-unique** when two or more distinct verified
states exist; **missed** when the map says no steady state but the scan verifies one. Units
d = ρ_p = g = 1. Resumable: rows are written atomically after every case, a rerun skips cases
already recorded unless ``--force``.

Writes ``validation/results/bvp_states.csv`` and ``.json``.

Usage: ``python -m validation.bvp_states_map [--closures printed,full_pressure] [--theta 24,26,28]
[--en 0.7] [--n-scan 160] [--force]``
"""

from __future__ import annotations

import argparse
import csv
import json
import time

from harness import layout

from continuum.bvp_states import SAME_H_REL, scan_states
from continuum.fileio import atomic_write_csv, atomic_write_text
from continuum.model import M_PERIODIC, EKTModel

OUT = layout.EXISTENCE_DIR
CSV = layout.BVP_STATES
JSON = CSV.with_suffix(".json")
CLOSURES = ("printed", "full_pressure")
EN = (0.5, 0.6, 0.7)
THETA = (24, 26, 28, 29, 30, 31, 32)
#: Points of the scan in ln ν_t (a ratio of 1.056 between neighbours over [1e-4, ν_c − 1e-3]).
N_SCAN = 160
#: The map's h and a scanned state's are the same state within this relative difference (the
#: map's solves and the scan's polishes use the same tolerance 1e-6; measured agreement 1e-8).
MAP_SAME_H_REL = 1e-4
COLUMNS = ("top", "en", "theta", "map_status", "map_h", "n_states", "verdict", "h", "nu_max", "nu_t", "nu_b",
           "u_top", "includes_map_state", "brackets", "polished", "n_scan", "wall_s")


def _map_rows(closure: str) -> dict[tuple[float, float], dict]:
    path = OUT / f"existence_bvp_{closure}.csv"
    if not path.exists():
        return {}
    with open(path, newline="") as fh:
        return {(round(float(r["en"]), 3), round(float(r["theta"]), 3)): r for r in csv.DictReader(fh)}


def verdict(map_status: str, map_h: float | None, hs: list[float]) -> tuple[str, bool | None]:
    """("unique" | "non-unique" | "missed" | "none found" | "map state not found", includes_map_state).

    >>> verdict("ok", 66.57, [44.44, 66.57])
    ('non-unique', True)
    >>> verdict("no_steady_state", None, [21.0])
    ('missed', None)
    >>> verdict("ok", 44.44, [])
    ('map state not found', False)
    """
    includes = None
    if map_status == "ok" and map_h is not None:
        includes = any(abs(h - map_h) <= MAP_SAME_H_REL * max(h, map_h) for h in hs)
    n = len(hs) + (1 if includes is False else 0)
    if n >= 2:
        return "non-unique", includes
    if map_status == "ok":
        return ("unique" if includes else "map state not found"), includes
    return ("missed" if hs else "none found"), includes


def run_case(closure: str, en: float, theta: float, map_row: dict | None, n_scan: int) -> dict:
    t0 = time.perf_counter()
    model = EKTModel(en=en, theta_deg=float(theta), holdup=M_PERIODIC, top=closure)
    found, n_br, polished = scan_states(model, n_scan=n_scan)
    hs = [float(r.profile["z"][-1]) for r, _ in found]
    status = (map_row or {}).get("status", "")
    map_h = float(map_row["h"]) if map_row and map_row.get("h") else None
    v, inc = verdict(status, map_h, hs)

    def col(key, fn):
        return ";".join(f"{fn(r):.6g}" for r, _ in found)

    return {"top": closure, "en": en, "theta": float(theta), "map_status": status or "not in map", "map_h": map_h,
            "n_states": len(hs) + (1 if inc is False else 0), "verdict": v,
            "h": col("h", lambda r: r.profile["z"][-1]), "nu_max": col("nu_max", lambda r: r.profile["nu"].max()),
            "nu_t": col("nu_t", lambda r: r.profile["nu"][-1]), "nu_b": col("nu_b", lambda r: r.profile["nu"][0]),
            "u_top": col("u_top", lambda r: r.profile["u"][-1]), "includes_map_state": inc, "brackets": n_br,
            "polished": polished, "n_scan": n_scan, "wall_s": round(time.perf_counter() - t0, 2)}


def _load() -> list[dict]:
    if not JSON.exists():
        return []
    return json.loads(JSON.read_text())["rows"]


def _write(rows: list[dict]) -> None:
    rows = sorted(rows, key=lambda r: (r["top"], r["en"], r["theta"]))
    atomic_write_csv(CSV, rows, COLUMNS, lineterminator="\r\n")
    atomic_write_text(JSON, json.dumps({"rows": rows, "same_h_rel": SAME_H_REL, "map_same_h_rel": MAP_SAME_H_REL,
                                        "method": "continuum.bvp_states.scan_states"}, indent=1) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--closures", default=",".join(CLOSURES))
    ap.add_argument("--en", default=",".join(str(e) for e in EN))
    ap.add_argument("--theta", default=",".join(str(t) for t in THETA))
    ap.add_argument("--n-scan", type=int, default=N_SCAN)
    ap.add_argument("--force", action="store_true")
    a = ap.parse_args(argv)
    rows = _load()
    done = {(r["top"], r["en"], r["theta"]) for r in rows}
    for closure in a.closures.split(","):
        maps = _map_rows(closure)
        for en in (float(x) for x in a.en.split(",")):
            for th in (float(x) for x in a.theta.split(",")):
                key = (closure, en, th)
                if key in done and not a.force:
                    continue
                row = run_case(closure, en, th, maps.get((round(en, 3), round(th, 3))), a.n_scan)
                rows = [r for r in rows if (r["top"], r["en"], r["theta"]) != key] + [row]
                _write(rows)
                print(f"{closure} e_n={en} theta={th}: {row['verdict']} (h {row['h'] or '-'}; map {row['map_status']} "
                      f"{row['map_h']}) {row['wall_s']} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
