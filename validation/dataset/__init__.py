"""The committed DEM data set: what is worth keeping of a finished DEM run, and reading it back.

The front door of the package; one module per job: `files` (an entry's folder and files),
`identity` (the key of an entry), `runs` (a run folder reduced to profiles and partial averages),
`export` (a run into the data set), `entry` (an entry read back and verified), `catalog` (the
report's table of entries), `resume` (the bundle of runs in progress), `variants` (scene
variants beside their parent scene).

Units d = ρ_p = g = 1. A DEM run (``<root>/<engine>/<scenario>/<fidelity>/``, see `harness.dem`)
is exported to ``validation/results/dem_<fidelity>/<engine>/<scenario>/`` as:

- ``provenance.json``, ``status.json`` — copies of the run's own records;
- ``verdicts.json`` — the run's status, message, steady-state test and core statistics;
- ``energy.csv`` — the run's series t, KE, h, u_mean, steps;
- the run's last checkpoint (``checkpoint<suffix>``, a few hundred kB to ~2 MB), from which the
  run can be continued;
- ``profiles_w1.csv`` (w = 1 d with the eq. 17 correction), ``profiles_w1_raw.csv`` (w = 1 d,
  uncorrected) and ``profiles_w01.csv`` (w = 0.1 d), time-averaged over the run's snapshots with
  block-averaging standard errors (``*_se``), every column `harness.coarse_grain` outputs —
  never the snapshot series itself;
- ``manifest.json`` last: the SHA-256 of every file and the entry's key (the run's identity and
  the coarse-graining code), in the format of `validation.cache`.

An entry is written into a staging folder and moved into place in one rename, so a killed
export leaves either the old entry or the new one. `load_entry` returns an entry only if its
manifest verifies. The older ``dem_quick/<scenario>/`` layout (provenance, status and energy of
three YADE runs, no profiles) stays readable: `load_entry` returns it without profiles.
"""

from __future__ import annotations

from .files import (RESULTS_DIR, WIDTHS, CORE_WIDTHS, _combine_widths, EXPORTABLE, MAX_CHECKPOINT_BYTES,
                    entry_dir, LAYERING_FILE, SERIES_FILE, ATTRS_FILE, write_profiles, read_profiles,
                    RELABEL_FILE, BASE_PLANE_FILE, VARIANTS_DIR, RESUME_DIR)  # noqa: F401
from .identity import (RUN_IDENTITY, CG_MODULE, run_identity, cg_code, entry_key,
                       combined_cg_code)  # noqa: F401
from .runs import (snapshots, layering_history, _lay_row, coarse_grain_run, YZ_WIDTHS, _chunk_frames,
                   _coarse_grain, _state, window, _scene_of, MIN_CHUNK_SNAPSHOTS, reduce_to_chunk,
                   window_series, partial_profiles, _avg_cap)  # noqa: F401
from .entry import (Entry, _legacy_dir, CorruptEntry, manifest_problems, load_entry, entry_of,
                    list_entries)  # noqa: F401
from .export import (_last_checkpoint, _with_start_cost, base_plane, write_base_plane, filed_id,
                     export_run)  # noqa: F401
from .resume import bundled_runs, in_progress, _start_label  # noqa: F401
from .catalog import (_slab_T_valid, _cg_core, series_errors, window_drift, catalog,
                      _layering_series)  # noqa: F401
from .variants import VARIANT_SCENARIOS, variant_scenarios, variant_profiles  # noqa: F401
