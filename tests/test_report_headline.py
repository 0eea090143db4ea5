"""The report's first figure: the paper's Fig. 6 (e_n 0.5 at three angles), DEM against the EKT
routes that reached a steady state, the others named."""

from __future__ import annotations

import numpy as np
import pandas as pd

from validation import assemble


def test_the_headline_draws_dem_and_the_steady_routes_and_names_the_others(tmp_path):
    z = np.linspace(0, 20, 101)
    prof = pd.DataFrame({"z": z, "nu": np.where(z < 18, 0.55, 0.0), "T": 0.05 + 0 * z, "vx": 0.3 * z,
                         "nu_se": 0.01 + 0 * z, "T_se": 1e-3 + 0 * z, "vx_se": 0.05 + 0 * z})
    line = {"z": z, "nu": 0.55 + 0 * z, "T": 0.05 + 0 * z, "u": 0.31 * z}
    res = {"scenarios": {
        "en0.5-th24": {"dem": {"profile": prof},
                       "routes": {"bvp": {"status": "no_steady_state", "profile": None},
                                  "algebraic": {"status": "ok", "profile": line}},
                       "dem_bc_routes": {"bvp (DEM top+base)": {"status": "ok", "profile": line}}},
        "en0.5-th26": {"dem": {"profile": None}, "routes": {"algebraic": {"status": "ok", "profile": line}}},
        "en0.7-th26": {"dem": {"profile": prof}, "routes": {"algebraic": {"status": "ok", "profile": line}}}}}
    (tmp_path / "figures").mkdir()
    html = assemble._headline(res, tmp_path / "figures", tmp_path)
    assert "headline_fig6.png" in html
    data = pd.read_csv(tmp_path / "figures" / "headline_fig6.csv")
    assert set(data["scene"]) == {"en0.5-th24 (no steady state: bvp)"}  # no DEM at 26°, 0.7 is not Fig. 6
    assert set(data["source"]) == {"DEM", "algebraic", "bvp (DEM top+base)"}
    assert assemble._headline({"scenarios": {}}, tmp_path / "figures", tmp_path) == ""
