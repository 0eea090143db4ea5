"""Predicted cost of a DEM run from measured rates: `predict_cost(scenario, fidelity, engine)`.

Units d = ρ_p = g = 1 (times in (d/g)^½). A run's steps are its simulated time over Δt = t_c/50
of the level's contacts; its wall time is steps × particles / (the engine's measured
particle-steps per second). Rates come from committed measurements only, never from a guess:

1. the provenance of committed runs of the same engine (``validation/results/dem_*/**/
   provenance.json``: steps, wall_s and particles of whole runs, process start-ups included);
2. else the DEM benchmarks (``benchmarks/results/bench_dem.json`` for YADE, ``lammps.json``
   for LAMMPS: timed segments).

The simulated time is the settle cap (none for a run continued from another state), the flow
phase until steady (the median t_steady of the level's committed runs of the same start kind,
at least flow_t_min; without such runs max(flow_t_min, 2 × steady_window)) and averaging to its
cap (``seconds``, ``steps``). The median covers only runs that became steady, so ``seconds`` is
a typical, not an upper, figure; ``seconds_max``/``steps_max`` is every phase at its cap (a flow
that is never steady). Rates come from committed runs of a similar size (`SIZE_FACTOR`).
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

from harness import layout

from . import fidelity as fid_mod
from .contact import ContactParameters
from .starts import end_times, start_kind

RUN_RESULTS = layout.RESULTS_DIR
BENCH_RESULTS = layout.BENCH_DIR


def _n_particles(d: dict) -> int:
    return int(d.get("n_flowing", 0)) + int(d.get("n_base", 0))


def _read(paths) -> list[tuple[Path, dict]]:
    out = []
    for p in paths:
        try:
            out.append((p, json.loads(p.read_text())))
        except (OSError, json.JSONDecodeError):
            continue
    return out


def _committed_with_paths(results: Path) -> list[tuple[Path, dict]]:
    # the entries' namespace dem_<level>/ only: the resume bundle (`layout.RESUME_DIR`, copies of
    # runs in progress, not measurements) lies outside it
    return _read(sorted(Path(results).glob("dem_*/**/provenance.json")))


def _committed(results: Path):
    for _, d in _committed_with_paths(results):
        yield d


#: Committed runs within this factor of a scene's particle number set its rate (an engine's
#: particle-steps per second falls with the scene's size: YADE measured 1.25e6 at 1055 spheres,
#: 0.6e6 at 3680); with none that close, every committed run of the engine does.
SIZE_FACTOR = 1.5


def committed_rates(engine: str, results: Path = RUN_RESULTS, n_particles: int | None = None) -> list[float]:
    """Particle-steps per wall second of the committed runs of ``engine`` (of a similar size to
    ``n_particles`` when there are such runs)."""
    rates, near = [], []
    for d in _committed(results):
        n = _n_particles(d.get("effective_scenario") or {})
        if d.get("engine") == engine and d.get("wall_s") and d.get("steps") and n:
            r = float(d["steps"]) * n / float(d["wall_s"])
            rates.append(r)
            if n_particles and 1 / SIZE_FACTOR <= n / n_particles <= SIZE_FACTOR:
                near.append(r)
    return near or rates


def committed_t_steady(fidelity: str, continued: bool, results: Path = RUN_RESULTS) -> list[float]:
    """Measured flow time to steady state of the committed runs at ``fidelity`` (any engine),
    started from rest or from another state (``continued``). A run continued from its own
    scene's steady end state (a fresh averaging window, `starts.start_kind`) is left out: its
    time is the steady test's minimum window, not a relaxation."""
    main = _committed_with_paths(results)
    sets = _read(sorted(Path(results).glob("variants/*/dem_*/*/*/provenance.json")))
    ends = end_times((((d.get("fidelity") or {}).get("name"), d.get("engine"), p.parent.name), d.get("t_end"))
                     for p, d in main + sets)
    out = []
    for p, d in main:
        name = (d.get("fidelity") or {}).get("name")
        own = start_kind(d.get("start_from"), d.get("scenario"), name, d.get("engine"),
                         ends.get((name, d.get("engine"), p.parent.name), ())) == "own end state"
        if name == fidelity and d.get("t_steady") is not None and bool(d.get("start_from")) == continued and not own:
            out.append(float(d["t_steady"]))
    return out


def benchmark_rates(engine: str, bench: Path = BENCH_RESULTS) -> list[float]:
    """Particle-steps per wall second of the committed DEM benchmarks of ``engine``."""
    rates: list[float] = []
    try:
        if engine == "yade":
            d = json.loads((Path(bench) / "bench_dem.json").read_text())
            rates = [float(p["particle_steps_per_s"]) for p in d.get("probes", []) if p.get("particle_steps_per_s")]
        elif engine == "lammps":
            d = json.loads((Path(bench) / "lammps.json").read_text())
            rates = [float(p["lammps"]["particle_steps_per_s"]) for p in d.get("pairs", [])]
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError):
        return []
    return rates


def predict_cost(scenario, fidelity, engine="yade", *, results: Path = RUN_RESULTS,
                 bench: Path = BENCH_RESULTS, continued: bool = False) -> dict:
    """Predicted {seconds, steps, seconds_max, steps_max, particle_steps_per_s, n_particles, dt,
    t_simulated, basis} of one run (see the module docstring). ``engine``: a name or an engine
    object. ``seconds`` is None when no rate of that engine is committed. ``continued``: the run
    starts from another run's state (no settling; the time to steady state is the median measured
    for such starts at this level, when there are any)."""
    from harness import scenarios as sc_mod

    name = engine if isinstance(engine, str) else engine.name
    sc = scenario if isinstance(scenario, sc_mod.Scenario) else sc_mod.get(scenario)
    fid = fid_mod.get(fidelity)
    eff = fid.apply(sc)
    dt = ContactParameters.from_restitution(eff.en, eff.kn, eff.mu if "friction" in eff.effects() else 0.0,
                                            eff.mu_wall).dt
    settle = 0.0 if continued else fid.settle_t_max
    measured = committed_t_steady(fid.name, continued, results)
    t_flow = max(fid.flow_t_min, statistics.median(measured) if measured else 2.0 * fid.steady_window)
    t_typ = settle + t_flow + fid.avg_t_max
    t_max = settle + fid.flow_t_max + fid.avg_t_max
    steps, steps_max = int(round(t_typ / dt)), int(round(t_max / dt))
    n = eff.n_flowing + eff.n_base
    rates, basis = committed_rates(name, results, n), f"median of committed {name} runs"
    if not rates:
        rates, basis = benchmark_rates(name, bench), f"median of committed {name} benchmarks"
    out = {"steps": steps, "steps_max": steps_max, "n_particles": n, "dt": dt, "t_simulated": t_typ,
           "t_simulated_max": t_max, "engine": name, "fidelity": fid.name, "scenario": sc.id}
    if not rates:
        return dict(out, seconds=None, seconds_max=None, particle_steps_per_s=None,
                    basis=f"no committed {name} run or benchmark to take a rate from")
    rate = statistics.median(rates)
    flow = (f"; steady after {t_flow:.0f} (d/g)^1/2, the median of {len(measured)} committed "
            f"{'continued' if continued else 'from-rest'} runs" if measured else "")
    return dict(out, seconds=steps * n / rate, seconds_max=steps_max * n / rate, particle_steps_per_s=rate,
                basis=f"{basis} ({len(rates)}), {rate:.3g} particle-steps/s{flow}")


def format_seconds(s: float | None) -> str:
    if s is None:
        return "unknown"
    return f"{s / 3600:.1f} h" if s > 5400 else f"{s / 60:.0f} min" if s > 90 else f"{s:.0f} s"


def chain_cost(steps: float, wall_s: float, start_from: dict | None, scenario: str, fidelity: str,
               engine: str) -> tuple[float, float]:
    """(steps, wall_s) of a run together with the runs it continues: a run started from the end
    state of a run of the *same* scenario, level and engine is that flow continued (e.g. averaged
    again after a drifting window), so its cost is its own plus the start's chain (``start_from``'s
    ``chain_steps``/``chain_wall_s``, recorded when it was adopted or at export). A start from
    another scenario, level or engine is a choice of initial state, not part of this flow's cost.
    Units: steps and wall-clock seconds.

    >>> chain_cost(10, 2.0, {"scenario": "a", "fidelity": "paper", "chain_steps": 5, "chain_wall_s": 1.0},
    ...            "a", "paper", "lammps")
    (15, 3.0)
    >>> chain_cost(10, 2.0, {"scenario": "b", "fidelity": "paper", "chain_steps": 5, "chain_wall_s": 1.0},
    ...            "a", "paper", "lammps")
    (10, 2.0)
    """
    s = start_from or {}
    same = (s.get("scenario") == scenario and s.get("fidelity") == fidelity
            and s.get("engine", engine) == engine and s.get("chain_steps") is not None)
    if not same:
        return steps, wall_s
    return steps + s["chain_steps"], wall_s + float(s.get("chain_wall_s") or 0.0)


def start_cost(start_prov: dict) -> dict:
    """What a run records of the run it starts from: that run's own steps and wall_s and its
    chain (`chain_cost`), from the start's provenance."""
    st, w = start_prov.get("steps"), start_prov.get("wall_s")
    return {"steps": st, "wall_s": w, "chain_steps": start_prov.get("chain_steps", st),
            "chain_wall_s": start_prov.get("chain_wall_s", w)}
