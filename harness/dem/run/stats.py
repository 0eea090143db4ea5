"""Statistics of a run's averaging window for its stopping rule: the core's slab ν, u, T, their
relative standard errors, and the glued base's measured edge gap; and how the run's JSON labels
those values (`slab_labelled`).

Units d = ρ_p = g = 1 (lengths in d, velocities in (g d)^½, T in g d). The window is the chunks
and snapshot files of `harness.dem.chunks.window`; the slab estimates are `harness.dem.profiles`'s.
"""

from __future__ import annotations

import math
from pathlib import Path

from .. import chunks, profiles

#: What the run's ``core`` values are: the stopping rule's slab estimates, not the CG profiles'.
SLAB_ESTIMATOR = ("slab: time mean of per-snapshot 1 d slab values (harness.dem.profiles), the stopping rule's "
                  "estimate; the report's CG values at w = 1 d carry the plain names there")
#: The keys of `core_stats` (those the summary has).
CORE_KEYS = ("n_snapshots", "h", "nu_core", "u_core", "T_core", "u_b", "nu_core_relse", "u_core_relse",
             "T_core_relse", "max_core_relse", "T_about")


def slab_labelled(core: dict) -> dict:
    """``core`` with each value also under a ``slab_`` name and the estimator stated (keys are
    added, none renamed: the run's JSON is a contract)."""
    if not core:
        return {}
    out = dict(core)
    out.update({f"slab_{k}": v for k, v in core.items() if not k.startswith("slab_") and k != "estimator"})
    out["estimator"] = SLAB_ESTIMATOR
    return out


def core_stats(parts: list, snaps: list[Path]) -> dict:
    """Core statistics (`CORE_KEYS`) of a window made of chunks ``parts`` and snapshot files
    ``snaps``; with fewer than 4 snapshots only their number and an infinite ``max_core_relse``."""
    n = sum(c.n for c in parts) + len(snaps)
    if n < 4:
        return {"n_snapshots": n, "max_core_relse": math.inf}
    stats = [c.slab() for c in parts] + ([profiles.slab_stats(snaps)] if snaps else [])
    a = profiles.summarize(profiles.combine(stats))
    return {k: a[k] for k in CORE_KEYS if k in a}


def window_core_stats(run_dir: Path, st) -> dict:
    """`core_stats` of the run's averaging window (``st``: a state or the dict of a state.json)."""
    return core_stats(*chunks.window(Path(run_dir), st))


def base_gap(snaps: list[Path], n_base: int) -> float | None:
    """Measured mean edge gap (d) of the generated glued layer in the window's first snapshot, for
    the report; None without snapshots, for a base of fewer than 3 spheres, or if it fails."""
    if not snaps or n_base < 3:
        return None
    try:
        return profiles.base_edge_gap(profiles.load_snapshot(snaps[0]))
    except Exception:  # noqa: BLE001 - a diagnostic must not sink a run
        return None
