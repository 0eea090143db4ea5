"""Combining time averages of consecutive parts of one averaging window (partial averages kept
across work sessions, :mod:`harness.dem.chunks`) into one, with its standard error.

Units d = rho_p = g = 1. Kept apart from :mod:`harness.cg.averaging`: it works on the frames that
module writes, not on snapshots, so the coarse-graining itself (and its code hash, the key of the
committed DEM profiles) does not depend on it.
"""

from __future__ import annotations

import numpy as np

from .averaging import SCALARS
from .fields import RATIO_FIELDS


def combine_frames(frames: list):
    """One time average from :meth:`CGAccumulator.frame` results of consecutive, independent parts
    of one window on the same z grid (partial averages kept across work sessions,
    :mod:`harness.dem.chunks`). Each density field's mean is the snapshot-weighted mean of the
    parts; a ratio field's (:data:`~harness.cg.fields.RATIO_FIELDS`, a ratio of time means in each
    part) is weighted by n_i rho_i(z), which makes V and T exactly the ratio of the combined time
    means, and gamma_dot so up to sum n_i ∂_z rho_i (V_i - V) / sum n_i rho_i, a product of two
    part-to-part differences (NaN in a part stays NaN); ``<field>_se`` = sqrt(sum (w_i se_i)^2) /
    sum w_i with these weights w_i, the standard error of a weighted mean of independent partial means; ``dEf_dt`` and its error are weighted
    by each part's time span. The base scalars combine like the fields; ``attrs`` say how many
    parts were combined."""
    import pandas as pd

    if not frames:
        raise ValueError("no frames to combine")
    if len(frames) == 1:
        return frames[0]
    z = frames[0]["z"].to_numpy()
    for f in frames[1:]:
        # a part read back from CSV keeps 8 significant digits of its grid
        if len(f) != len(z) or not np.allclose(f["z"].to_numpy(), z, rtol=0, atol=1e-7 * (1.0 + np.ptp(z))):
            raise ValueError("frames on different z grids cannot be combined")
    n = np.array([f.attrs["n_snapshots"] for f in frames], float)
    span = np.array([(f.attrs["t_last"] - f.attrs["t_first"]) for f in frames], float)

    def mean_se(vals, ses, wts):
        vals, ses = np.asarray(vals, float), np.asarray(ses, float)
        wts = np.asarray(wts, float)
        if wts.ndim == 1:
            wts = wts.reshape((-1,) + (1,) * (vals.ndim - 1))
        tot = wts.sum(0)
        return (wts * vals).sum(0) / tot, np.sqrt(((wts * ses) ** 2).sum(0)) / tot

    cols = {"z": z}
    has_rho = all("rho" in f for f in frames)
    rho_w = np.stack([ni * f["rho"].to_numpy() for ni, f in zip(n, frames)]) if has_rho else None
    for name in frames[0].columns:
        if name == "z" or name.endswith("_se"):
            continue
        w = span if name == "dEf_dt" else rho_w if (name in RATIO_FIELDS and has_rho) else n
        ses = [f[f"{name}_se"].to_numpy() if f"{name}_se" in f else np.full(len(z), np.nan) for f in frames]
        cols[name], cols[f"{name}_se"] = mean_se([f[name].to_numpy() for f in frames], ses, w)
    order = [c for c in frames[0].columns] + [c for c in cols if c not in frames[0].columns]
    df = pd.DataFrame({c: cols[c] for c in order if c in cols})
    a0 = frames[0].attrs
    attrs = dict(a0)
    attrs.update(n_snapshots=int(n.sum()), t_first=min(f.attrs["t_first"] for f in frames),
                 t_last=max(f.attrs["t_last"] for f in frames),
                 contacts=all(f.attrs.get("contacts", True) for f in frames),
                 contact_fields_nan=sorted({c for f in frames for c in f.attrs.get("contact_fields_nan", [])}),
                 stderr=f"combined from {len(frames)} partial averages (independent means: sqrt(sum (w_i se_i)^2) / "
                        f"sum w_i, w_i = n_i, n_i rho_i for the ratio fields)"
                        f"; parts: " + " | ".join(str(f.attrs.get("stderr")) for f in frames),
                 parts=[{"n_snapshots": int(f.attrs["n_snapshots"]), "t_first": f.attrs["t_first"],
                         "t_last": f.attrs["t_last"]} for f in frames])
    for name in SCALARS:
        if not all(name in f.attrs for f in frames):  # a part from before the scalar existed: none
            attrs.pop(name, None)
            attrs.pop(f"{name}_se", None)
            continue
        attrs[name], attrs[f"{name}_se"] = (float(v) for v in mean_se(
            [f.attrs[name] for f in frames], [f.attrs[f"{name}_se"] for f in frames], n))
    df.attrs.update(attrs)
    return df
