"""The kind of a DEM run's start, from its provenance's ``start_from`` record.

A run starts from rest (settled, then tilted), from another run's end state (a neighbouring
angle or e_n, a shorter level, the other engine), from a packing of a continuum solution, or
from its own scene's steady end state at the same level (a fresh averaging window of a flow
that was already steady). The last kind says nothing about how long a flow takes to become
steady — its steady test passes after the test's minimum window — so time-to-steady statistics
leave it out and follow the chain to its first run instead.

>>> start_kind({}, "en0.7-th26", "paper")
'rest'
>>> start_kind({"continuum": "bvp", "h": 18.5}, "en0.7-th26", "paper")
'continuum'
>>> start_kind({"scenario": "en0.7-th24", "fidelity": "paper", "t": 776.0}, "en0.7-th26", "paper")
'another run'
>>> start_kind({"scenario": "en0.7-th26", "fidelity": "paper", "t": 1576.0}, "en0.7-th26", "paper")
'own end state'

Names change (an entry filed under another name than its run had, ``relabel.json`` beside it),
so a start is also its own end state when its time is the end time of a committed entry of the
same scene, level and engine (``ends``):

>>> start_kind({"scenario": "en0.7-th26-base130", "fidelity": "paper", "t": 1576.0}, "en0.7-th26", "paper",
...            ends=[1576.0])
'own end state'
"""

from __future__ import annotations

from typing import Any, Iterable

def end_times(entries: Iterable[tuple[tuple[str, str, str], float | None]]) -> dict[tuple[str, str, str], list[float]]:
    """{(level, engine, filed scene): end times} from ((level, engine, filed scene), t_end) pairs
    of committed entries (named sets included: a fresh window's earlier one is kept there), the
    ``ends`` that `start_kind` compares a start's time with.

    >>> end_times([(("paper", "lammps", "a"), 10.0), (("paper", "lammps", "a"), 20.0), (("paper", "lammps", "b"), None)])
    {('paper', 'lammps', 'a'): [10.0, 20.0]}
    """
    out: dict[tuple[str, str, str], list[float]] = {}
    for key, t in entries:
        if t is not None:
            out.setdefault(key, []).append(float(t))
    return out


#: The kinds, in the words of the report's tables.
KINDS = ("rest", "another run", "continuum", "own end state")


def start_kind(start_from: dict[str, Any] | None, scenario: str, fidelity: str,
               engine: str | None = None, ends: Iterable[float] = ()) -> str:
    """One of `KINDS` for a run of ``scenario`` at ``fidelity`` (on ``engine``) that started
    from ``start_from`` (its provenance record; empty or None: from rest); ``ends``: the end
    times (d/g)^½ of the committed entries filed under the same scene, level and engine."""
    s = start_from or {}
    if not s:
        return "rest"
    if s.get("continuum"):
        return "continuum"
    same_engine = engine is None or s.get("engine", engine) == engine
    t = s.get("t")
    at_an_end = t is not None and any(abs(float(t) - float(e)) < 1e-6 for e in ends)
    if (s.get("scenario") == scenario or at_an_end) and s.get("fidelity") == fidelity and same_engine:
        return "own end state"
    return "another run"
