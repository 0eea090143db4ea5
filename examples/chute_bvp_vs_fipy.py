r"""Steady EKT chute flow solved twice: as a boundary-value problem and by time relaxation.

Units d = ρ_p = g = 1 (lengths in particle diameters, velocities in (g d)^½, T in g d).
This is the paper's periodic scene at e_n = 0.7, θ = 26°, μ = 0.45, with the full EKT pressure
fixed at the top (the closure with steady states at the paper's scenes):

>>> from continuum.model import EKTModel
>>> from continuum import routes
>>> model = EKTModel(en=0.7, theta_deg=26.0, top="full_pressure")

The first route collocates the steady equations (eqs. 19, 20, 36–40) on an adaptive mesh
(`scipy.integrate.solve_bvp`); the second integrates the time-dependent equations on a FiPy
finite-volume grid of 100 cells of equal mass until they stop changing:

>>> bvp = routes.solve("bvp", model, tol=1e-6)
>>> fipy = routes.solve("fipy", model, cells=100, tol=1e-6)
>>> bvp.status, fipy.status
('ok', 'ok')

Both are the same flow. Compare what a reader of the paper would read off: the flow height h,
the solid fraction ν_b, slip u_b and temperature T_b at the base, and the surface velocity.
The tolerance is FiPy's grid error at 100 cells. In the committed refinement study
(`validation/results/fipy_refinement.csv`), 100 cells are within 1.4 % of 400 cells in all five
observables at the eight steady paper cases (T_b is the largest). The difference is 5× smaller at
200 cells, which is second-order convergence. 2 % is that error with a margin; the BVP's own
error at tol = 1e-6 is far below it.

>>> import numpy as np
>>> def observables(r):
...     p = r.profile
...     return np.array([p["z"][-1], p["nu"][0], p["u"][0], p["u"][-1], p["T"][0]])
>>> np.allclose(observables(fipy), observables(bvp), rtol=0.02, atol=0)
True

Profile by profile, on the BVP's mesh: the velocity agrees to within 2 % of its surface value
everywhere. The solid fraction and temperature agree in the dense core. Near the free surface they
change over a fraction of a diameter, and 100 cells do not resolve that.

>>> z = bvp.profile["z"]
>>> u_f = np.interp(z, fipy.profile["z"], fipy.profile["u"])
>>> bool(np.max(np.abs(u_f - bvp.profile["u"])) < 0.02 * bvp.profile["u"][-1])
True
>>> core = (z > z[0] + 2.0) & (z < z[-1] - 4.0)
>>> all(np.allclose(np.interp(z[core], fipy.profile["z"], fipy.profile[k]), bvp.profile[k][core], rtol=0.02)
...     for k in ("nu", "T"))
True

Run as a script, it plots both (BVP solid, FiPy dashed) and writes the figure and its CSV:

    python examples/chute_bvp_vs_fipy.py            # -> chute_bvp_vs_fipy.png, .csv
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    import pandas as pd

    from continuum import routes
    from continuum.model import EKTModel

    model = EKTModel(en=0.7, theta_deg=26.0, top="full_pressure")
    bvp = routes.solve("bvp", model, tol=1e-6)
    fipy = routes.solve("fipy", model, cells=100, tol=1e-6)
    fig, axes = plt.subplots(1, 3, figsize=(9, 3.6), sharey=True)
    rows = []
    for name, r, style in (("BVP", bvp, "-"), ("FiPy (100 cells)", fipy, "--")):
        for ax, k, label in zip(axes, ("nu", "u", "T"), ("ν", "u / (g d)$^{1/2}$", "T / (g d)")):
            ax.plot(r.profile[k], r.profile["z"], style, color="k", label=name)
            ax.set_xlabel(label)
        rows += [{"route": name, "z": z, "nu": n, "u": u, "T": t}
                 for z, n, u, t in zip(r.profile["z"], r.profile["nu"], r.profile["u"], r.profile["T"])]
    axes[0].set_ylabel("z / d")
    axes[0].legend(loc="lower left", frameon=False)
    fig.suptitle(f"EKT, e_n = {model.en}, θ = 26°, full-pressure top", fontsize=10)
    fig.tight_layout()
    out = Path("chute_bvp_vs_fipy")
    fig.savefig(out.with_suffix(".png"), dpi=150)
    pd.DataFrame(rows).to_csv(out.with_suffix(".csv"), index=False)
    print(f"BVP {bvp.status}, FiPy {fipy.status}; wrote {out.with_suffix('.png')} and {out.with_suffix('.csv')}")
