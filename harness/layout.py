"""Where the committed data set lives: every path of ``validation/results/`` and ``benchmarks/results/``,
in one place (a state point owns its paths, as in signac's ``job.py``).

The layout, under `RESULTS_DIR`:

- ``dem_<level>/<engine>/<scenario>/``: one committed DEM entry (`entry_dir`); the oldest entries
  sit at ``dem_<level>/<scenario>/`` (`legacy_entry_dir`, YADE only);
- ``variants/<set>/dem_<level>/…``: named sets of entries that answer a side question (an
  earlier averaging window, a continuation path), never a scene's entry (`named_sets`);
- ``resume_bundle/<engine>/<scenario>/<level>/``: runs still going when a session stopped
  (`RESUME_DIR`, not measurements; outside the ``dem_<level>`` namespace, so no glob of the
  entries can mistake them for one);
- ``report_<level>[_<engine>]/``: committed reports (written where `harness validate --out` says);
- the committed continuum maps and fits beside them (`EXISTENCE_DIR`, `BASELINE_PARAMS`, ...).

Benchmarks write to `BENCH_DIR`. Nothing here reads or writes files; each module that does
takes its paths from here.
"""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: The scenario files (the paper's matrix, scene variants), the input of every stage.
SCENARIO_DIR = REPO / "validation" / "scenarios"
#: The committed results of the validation (DEM entries, maps, reports).
RESULTS_DIR = REPO / "validation" / "results"
#: Benchmark results (`benchmarks/`).
BENCH_DIR = REPO / "benchmarks" / "results"
#: Named sets of entries under the results root (``variants/<set>/dem_<level>/…``).
VARIANTS_DIR = "variants"
#: Runs in progress when a session stopped (`scripts/dem_resume_bundle`); copies, not measurements.
RESUME_DIR = "resume_bundle"
#: The committed existence maps (`validation/bvp_existence.py`, `validation/bvp_vs_fipy.py`).
EXISTENCE_DIR = RESULTS_DIR
#: Every verified steady state the BVP's top-down scan finds per case (`validation/bvp_states_map.py`).
BVP_STATES = RESULTS_DIR / "bvp_states.csv"
#: The fitted parameter sets of the μ(I) and NGF baselines.
BASELINE_PARAMS = RESULTS_DIR / "baseline_params.json"
#: The FiPy verdict table (`validation/fipy_verdicts.py`).
FIPY_VERDICTS = RESULTS_DIR / "fipy_verdicts.csv"
#: The relabelling record of the data set (entries filed under the scene they ran).
RELABEL_RECORD = RESULTS_DIR / "relabel.json"


def level_dir(results_root: str | Path, fidelity: str) -> Path:
    """``<root>/dem_<fidelity>``."""
    return Path(results_root) / f"dem_{fidelity}"


def entry_dir(results_root: str | Path, fidelity: str, engine: str, scenario: str) -> Path:
    """The directory of one committed DEM entry.

    >>> entry_dir("/r", "paper", "lammps", "en0.7-th26").as_posix()
    '/r/dem_paper/lammps/en0.7-th26'
    """
    return level_dir(results_root, fidelity) / engine / scenario


def legacy_entry_dir(results_root: str | Path, fidelity: str, scenario: str) -> Path:
    """Where an entry of the oldest layout (no engine folder) sits."""
    return level_dir(results_root, fidelity) / scenario


def named_sets(results_root: str | Path) -> list[tuple[str, Path]]:
    """("main", root) and (name, root of the set) of every named set of entries."""
    root = Path(results_root)
    return [("main", root)] + [(p.name, p) for p in sorted((root / VARIANTS_DIR).glob("*")) if p.is_dir()]

