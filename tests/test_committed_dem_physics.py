"""DEM physics on the committed paper-level data set, engine-free (default run).

Units d = rho_p = g = 1. For every committed LAMMPS paper entry that passed its steady test:

- the steady verdict is reproduced from the committed ``energy.csv`` (the series up to the
  verdict's time, the recorded window and tolerance): the same verdict and the same window mean;
  a drift added to the same series is rejected (negative control);
- the energy budget of the committed w = 1 d profile closes (integral, base and pointwise
  closures of `harness.energy_budget`, with the committed base scalars), by the per-snapshot
  defect and by the separate terms; with the collisional dissipation Gamma raised by 20 % the
  terms do not (negative control).

The momentum balance and the basal weight on the same entries are in tests/test_boundary_values.py;
the top layer's in tests/test_top_layer.py.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from harness import energy_budget as eb
from harness.dem import steady
from validation import dataset

ROOT = dataset.RESULTS_DIR


def _steady_entries() -> list:
    out = []
    for fid, eng, sid in dataset.list_entries(ROOT):
        if fid != "paper" or eng != "lammps":
            continue
        d = dataset.entry_dir(ROOT, fid, eng, sid)
        try:
            v = json.loads((d / "verdicts.json").read_text()).get("steady_state") or {}
        except (OSError, ValueError):
            continue
        if v.get("steady") and (d / "energy.csv").exists():
            out.append(pytest.param(d, id=sid))
    return out


ENTRIES = _steady_entries()


def _verdict(d, drift: float = 0.0):
    v = json.loads((d / "verdicts.json").read_text())["steady_state"]
    e = pd.read_csv(d / "energy.csv")
    t = e["t"].to_numpy()
    m = t <= v["t"] + 1e-9
    series = {k: e[k].to_numpy()[m].astype(float) for k in v["series"]}
    if drift:  # a linear drift of `drift` x the mean over the window, added to KE
        t0 = v["t"] - v["window"]
        series["KE"] = series["KE"] + drift * np.mean(series["KE"]) * np.clip((t[m] - t0) / v["window"], 0, None)
    return v, steady.steady_verdict(t[m], series, v["window"], v["tol"])


def test_the_committed_data_set_has_steady_paper_entries():
    assert len(ENTRIES) >= 9  # the nine paper scenes on the paper base are steady (claim 6)


@pytest.mark.parametrize("d", ENTRIES)
def test_the_steady_verdict_is_reproduced_from_the_committed_energy_series(d):
    v, r = _verdict(d)
    assert r.steady and r.reason == v["reason"]
    for k, s in v["series"].items():
        # the same samples, the same arithmetic: the window mean agrees to rounding
        assert r.to_dict()["series"][k]["mean"] == pytest.approx(s["mean"], rel=1e-12)
    # negative control: a 10 % rise over the window is far outside the 1 % tolerance and the
    # noise floor (4 % at most on these series), so it must not pass
    _, bad = _verdict(d, drift=0.10)
    assert not bad.steady


@pytest.mark.parametrize("d", ENTRIES)
def test_the_energy_budget_of_the_committed_profile_closes(d):
    prof = pd.read_csv(d / "profiles_w1.csv")
    scalars = json.loads((d / "cg_attrs.json").read_text())
    out = eb.energy_budget(prof, scalars=scalars)  # per-snapshot defect error model
    assert out["error_model"] == "defect" and out["closes"], {
        k: out[k] for k in ("integral_closes", "base_closes", "pointwise_closes")}
    # the same balance from the separate terms (production, dissipation, flux columns, their
    # standard errors added as if independent: the conservative model) closes too ...
    terms = prof.drop(columns=["budget_defect", "budget_defect_se"])
    assert eb.energy_budget(terms, scalars=scalars)["closes"]
    # ... and rejects 20 % more collisional dissipation (negative control): its 3-sigma band is
    # 0.8-2.9 (rho_p (g d)^3/2) on these entries, 5-15 % of the dissipation integral (~17), so
    # 20 % lies outside it on every entry (measured: 10 % is rejected on 13 of 15, 5 % on none)
    worse = terms.copy()
    worse["Gamma"] = 1.2 * worse["Gamma"]
    assert not eb.energy_budget(worse, scalars=scalars)["integral_closes"]
