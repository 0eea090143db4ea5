"""The files of one committed DEM entry: its folder (`entry_dir`), the names of the files in it, the
widths its profiles are coarse-grained at (`WIDTHS`), and reading and writing those profiles.

Units d = ρ_p = g = 1. Paths of the data set come from `harness.layout`; this module names only what
lies inside an entry.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from continuum.fileio import atomic_write_text
from harness import layout


RESULTS_DIR = layout.RESULTS_DIR


#: The coarse-grained widths of an entry: name → (w in d, eq. 17 correction, file name).
#: w = 0.5 and 0.25 d (uncorrected, on the w = 0.1 grid) complete the ladder of widths the
#: boundary values are extrapolated on (w -> 0 at z_b); entries exported before them hold three.
WIDTHS = {"w1": (1.0, True, "profiles_w1.csv"), "w1_raw": (1.0, False, "profiles_w1_raw.csv"),
          "w01": (0.1, False, "profiles_w01.csv"), "w05": (0.5, False, "profiles_w05.csv"),
          "w025": (0.25, False, "profiles_w025.csv")}


#: The widths every entry has (the rest may be missing from an older entry or partial average).
CORE_WIDTHS = ("w1", "w1_raw", "w01")


def _combine_widths(frames: list[dict[str, pd.DataFrame]]) -> dict[str, pd.DataFrame]:
    """Each width's frames combined (`harness.cg.combine.combine_frames`), for the widths every
    part holds (a window whose first part predates a width has none of it)."""
    from harness.cg.combine import combine_frames

    return {k: combine_frames([f[k] for f in frames]) for k in WIDTHS if all(k in f for f in frames)}


#: Run statuses an entry is made of: steady or not, the profiles are evidence; an ``ordered`` run
#: (crystallized, stopped before averaging) keeps its records, series and end state, no profiles.
EXPORTABLE = ("ok", "not_steady", "ordered")


#: Checkpoints larger than this are not committed (the data set is meant to stay small).
MAX_CHECKPOINT_BYTES = 4_000_000


def entry_dir(results_root: str | Path, fidelity: str, engine: str, scenario: str) -> Path:
    return layout.entry_dir(results_root, fidelity, engine, scenario)


#: Entry file of the run's layering history (`layering_history`).
LAYERING_FILE = "layering.csv"


#: File of an entry holding its window's per-snapshot slab profiles (`harness.dem.profiles.slab_series`).
SERIES_FILE = "slab_series.npz"


#: File of an entry holding each width's CG summary (``DataFrame.attrs``: grid, base scalars).
ATTRS_FILE = "cg_attrs.json"


def write_profiles(d: Path, profiles: dict[str, pd.DataFrame]) -> list[str]:
    """Write the profiles (8 significant digits) and their CG summaries into ``d``; returns the names."""
    names = []
    for name, df in profiles.items():
        atomic_write_text(d / WIDTHS[name][2], df.to_csv(index=False, float_format="%.8g"))
        names.append(WIDTHS[name][2])
    atomic_write_text(d / ATTRS_FILE, json.dumps({k: dict(v.attrs) for k, v in profiles.items()}, indent=1,
                                                 default=str) + "\n")
    return names + [ATTRS_FILE]


def read_profiles(d: Path) -> dict[str, pd.DataFrame]:
    """The profiles written by `write_profiles` (with their ``attrs``)."""
    try:
        attrs = json.loads((d / ATTRS_FILE).read_text())
    except (OSError, ValueError):
        attrs = {}
    out = {}
    for k, v in WIDTHS.items():
        if (d / v[2]).exists():
            out[k] = pd.read_csv(d / v[2])
            out[k].attrs.update(attrs.get(k, {}))
    return out


#: Beside an entry filed under another id than the one its provenance names: from where, and why.
RELABEL_FILE = "relabel.json"


#: Beside an entry: its base plane, glued and trapped spheres (`harness.dem.base_plane`).
BASE_PLANE_FILE = "base_plane.json"


#: Named variants of the data set: ``validation/results/variants/<name>/dem_<level>/…``, runs that
#: answer a side question (e.g. a continuation path) and must not stand in for a scene's entry.
VARIANTS_DIR = layout.VARIANTS_DIR


#: Where `scripts/dem_resume_bundle` keeps runs still going when a session stops.
RESUME_DIR = layout.RESUME_DIR
