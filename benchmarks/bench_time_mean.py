"""Error bars of a slowly wandering time mean: coverage of nominal 90 % intervals on AR(1) series
sampled like a paper-level averaging window (250 samples 2 (d/g)^½ apart; correlation times
τ_c = 10, 30, 60 (d/g)^½), for three estimators side by side:

- ``blocking``: the code base's Flyvbjerg–Petersen blocking with Jonsson's M-test
  (`harness.time_mean.blocking`), normal quantile;
- ``emcee``: τ from `emcee.autocorr.integrated_time` (Sokal window, c = 5, quiet), normal quantile;
- ``wandering``: `harness.time_mean.wandering_mean_error` (bias-corrected AR(1) τ lag by lag,
  never below Sokal's, variance bias removed, Student-t with n/τ − 1 dof).

Also a series that is not AR(1) (the sum of two AR(1) with τ_c 4 and 60 at equal variance) so
the estimator is not judged on its own model only. Run:
``.venv/bin/python benchmarks/bench_time_mean.py`` → ``benchmarks/results/time_mean.json`` and
``time_mean.png`` (+ CSV). Units: time in (d/g)^½; the series are dimensionless.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.time_mean import blocking, wandering_mean_error  # noqa: E402

N, DT, REPS = 250, 2.0, int(__import__("os").environ.get("REPS", 2000))
Z90 = 1.6448536269514722


def ar1(rng, tau_c, n, reps):
    phi = math.exp(-DT / tau_c)
    x = np.empty((reps, n))
    x[:, 0] = rng.normal(size=reps)
    s = math.sqrt(1 - phi * phi)
    for k in range(1, n):
        x[:, k] = phi * x[:, k - 1] + s * rng.normal(size=reps)
    return x


def cover(series, estimator):
    hits = 0
    ratios = []
    for x in series:
        m = x.mean()
        if estimator == "blocking":
            half = Z90 * float(blocking(x).se)
        elif estimator == "emcee":
            import emcee

            tau = float(emcee.autocorr.integrated_time(x, c=5, quiet=True)[0])
            half = Z90 * math.sqrt(x.var(ddof=1) * tau / len(x))
        else:
            half = wandering_mean_error(x).half90
        hits += abs(m) <= half
        ratios.append(half)
    return hits / len(series), float(np.median(ratios))


def main() -> None:
    import logging

    import emcee

    logging.getLogger("emcee").setLevel(logging.ERROR)  # its short-chain warning, once per series
    logging.disable(logging.WARNING)
    rng = np.random.default_rng(20261221)
    cases = {f"AR(1) tau_c = {t:g}": ar1(rng, t, N, REPS) for t in (10.0, 30.0, 60.0)}
    cases["AR(1) 4 + AR(1) 60"] = (ar1(rng, 4.0, N, REPS) + ar1(rng, 60.0, N, REPS)) / math.sqrt(2)
    rows = []
    for name, series in cases.items():
        for est in ("blocking", "emcee", "wandering"):
            cov, half = cover(series, est)
            rows.append({"case": name, "estimator": est, "coverage_90": cov, "median_half_width": half,
                         "repeats": len(series)})
            print(f"{name:22s} {est:10s} coverage {cov:.3f}  median half-width {half:.3f}", flush=True)
    out = ROOT / "benchmarks" / "results"
    doc = {"benchmark": "error of a slowly wandering time mean: coverage of nominal 90 % intervals",
           "samples": N, "spacing": DT, "repeats": REPS, "emcee": emcee.__version__,
           "command": ".venv/bin/python benchmarks/bench_time_mean.py", "rows": rows}
    (out / "time_mean.json").write_text(json.dumps(doc, indent=2) + "\n")
    import pandas as pd
    from matplotlib.figure import Figure

    df = pd.DataFrame(rows)
    df.to_csv(out / "time_mean.csv", index=False)
    fig = Figure(figsize=(5.2, 3.2))
    ax = fig.subplots()
    names = list(cases)
    for k, est in enumerate(("blocking", "emcee", "wandering")):
        d = df[df.estimator == est]
        ax.plot(np.arange(len(names)) + 0.15 * (k - 1), d.coverage_90, "os^"[k], label=est, mfc="none" if k < 2 else None)
    ax.axhline(0.90, color="k", lw=0.8)
    ax.axhline(0.88, color="0.6", lw=0.8, ls="--")
    ax.set_xticks(range(len(names)), [n.replace("AR(1) ", "") for n in names], fontsize=7)
    ax.set_ylabel("coverage of nominal 90 % intervals")
    ax.set_xlabel("series (250 samples, 2 (d/g)$^{1/2}$ apart)")
    ax.legend(fontsize=7, frameon=False, loc="lower left")
    fig.savefig(out / "time_mean.png", bbox_inches="tight", dpi=110)


if __name__ == "__main__":
    main()
