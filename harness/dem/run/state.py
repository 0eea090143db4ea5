"""The persistent state of one run (``state.json``) as a typed record: `RunState`.

Units d = ρ_p = g = 1 (times in (d/g)^½). The state says where a run is (phase, simulated time,
segment count), which checkpoint it continues from (path and sha256, plus the two previous
states as fall-backs in ``history``), and what it has decided so far (steady verdict, averaging
window, layering checks, final status). It is written after every segment, so a killed run
resumes from its last checkpoint.

The file format is a contract: states written by earlier versions of the harness must resume,
and a state read and written again must be the same file. So `RunState`

- writes the keys in the order they were first set (a fresh state's 21 keys, then each optional
  key when the run first records it; an optional key not yet recorded is absent from the file,
  which differs from one recorded as null);
- keeps keys it does not know as they are, in place (a newer harness's keys survive a resume by
  this one; the code cannot set a new unknown key, which catches a misspelt name);
- refuses a file that lacks one of the 21 keys every state has had since ``version`` 1
  (`from_dict` raises ValueError, as for a file that is not JSON);
- is also a mutable mapping over the keys the file holds, so code that reads a state.json as a
  plain dict (`harness.dem.chunks`, `validation.dataset`) and the run share their helpers.

The typed fields are read as attributes (``st.t``); an optional key not yet recorded reads as
None. Appending to an optional list goes through ``st.setdefault(key, []).append(...)`` (its
attribute is None until recorded), removing an optional key through ``st.pop(key, None)``.

>>> st = RunState(fingerprint="f")
>>> list(st)[:4], st.core is None, "core" in st
(['version', 'fingerprint', 'phase', 'segment'], True, False)
>>> st.update(phase="average", core={})
>>> list(st)[-1], RunState.from_dict(st.to_dict()) == st
('core', True)
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, MutableMapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from continuum.fileio import atomic_write_json

#: The state file's format version; a state of another version does not resume (the run starts again).
STATE_VERSION = 1


@dataclass(eq=False)
class RunState(MutableMapping):
    """One run's ``state.json`` (module docstring). Fields before ``import_state`` are always
    present; the others are recorded when the run first gets there and None until then."""

    #: format version (`STATE_VERSION`)
    version: int = STATE_VERSION
    #: sha256 of what the checkpoints' physics depends on (`harness.dem.run.spec.RunSpec.fingerprint`)
    fingerprint: str | None = None
    #: settle | flow | watch (past the first ordering) | average | done
    phase: str = "settle"
    #: number of segments run (the next one is ``seg_<segment + 1>``)
    segment: int = 0
    #: the checkpoint the run continues from, relative to the run directory, and its sha256
    checkpoint: str | None = None
    checkpoint_sha256: str | None = None
    #: simulated time (d/g)^½ and engine step count at that checkpoint
    t: float = 0.0
    iter: int = 0
    #: time the chute was tilted; flow time to the steady verdict; start of the averaging window
    t_tilt: float | None = None
    t_steady: float | None = None
    t_avg0: float | None = None
    #: index of the next snapshot to write (snapshots ``snap_<i>.npz``, i < snapshot_index, exist or did)
    snapshot_index: int = 0
    #: one record per segment run: name, phase, t_end, steps, wall_s, steps_per_s, threads
    segments: list[dict] = field(default_factory=list)
    #: engine steps and wall-clock seconds of this run's segments
    steps: int = 0
    wall_s: float = 0.0
    #: the last steady-state verdict of the flow phase (`harness.dem.steady.Verdict.to_dict`, plus ``t``)
    verdict: dict | None = None
    #: the two states before the last segment, as fall-backs for a corrupted checkpoint
    history: list[dict] = field(default_factory=list)
    #: whether the next segment starts the contacts afresh (a start with other contact parameters)
    reset_contacts: bool = False
    #: the run this one started from (scenario, fidelity, t, its cost; ``engine`` if another one)
    start_from: dict | None = None
    #: times the run was resumed; checkpoints found corrupted and given up
    resumes: int = 0
    recovered: list[str] = field(default_factory=list)
    # -- optional: absent from state.json until first recorded
    #: a start from another engine's run: its exported state (relative path) and sha256
    import_state: str | None = None
    import_sha256: str | None = None
    #: the engine's version string, from its last segment
    engine_version: str | None = None
    #: layering checks of the segments' end states (`harness.dem.order.Layering.to_dict`, plus ``t``)
    order: list[dict] | None = None
    #: with ``past_ordering``: when the flow first ordered, and the episodes watched since
    t_first_ordered: float | None = None
    t_ordered: float | None = None
    intermittency: dict | None = None
    #: first snapshot index of the averaging window
    avg_i0: int | None = None
    #: the stopping rule's core statistics of the window (`harness.dem.run.stats.core_stats`)
    core: dict | None = None
    #: measured mean edge gap of the glued base layer (d)
    base_gap: float | None = None
    #: the whole window's stationarity verdict (`harness.dem.steady.window_verdict`)
    avg_window: dict | None = None
    #: restarts of the averaging window (lost snapshots on resume, or a drifting window)
    avg_restarts: list[dict] | None = None
    #: segments run again after a start-up failure
    retries: list[dict] | None = None
    #: the run's end: status, message, whether the averaging reached the level's tolerance
    final_status: str | None = None
    final_message: str | None = None
    converged: bool | None = None
    #: the operator's request that ended the averaging (`harness.dem.run.window.request_finish`)
    finish_request: dict | None = None

    def __post_init__(self) -> None:
        keys = dict.fromkeys(ALWAYS)
        keys.update((k, None) for k in OPTIONAL if getattr(self, k) is not None)
        object.__setattr__(self, "_keys", keys)
        object.__setattr__(self, "_extra", {})

    def __setattr__(self, name: str, value: Any) -> None:
        if name not in _FIELDS:
            raise AttributeError(f"RunState has no field {name!r}")
        object.__setattr__(self, name, value)
        keys = self.__dict__.get("_keys")
        if keys is not None and name not in keys:
            keys[name] = None

    # ------------------------------------------------------------ the mapping of state.json
    def __getitem__(self, key: str) -> Any:
        if key not in self._keys:
            raise KeyError(key)
        return self._extra[key] if key in self._extra else getattr(self, key)

    def __setitem__(self, key: str, value: Any) -> None:
        if key in _FIELDS:
            setattr(self, key, value)
        elif key in self._extra:
            self._extra[key] = value
        else:
            raise KeyError(f"RunState has no field {key!r}")

    def __delitem__(self, key: str) -> None:
        if key not in self._keys:
            raise KeyError(key)
        if key in ALWAYS:
            raise KeyError(f"{key!r} is in every state; it cannot be removed")
        del self._keys[key]
        if key in self._extra:
            del self._extra[key]
        else:
            object.__setattr__(self, key, None)

    def __iter__(self) -> Iterator[str]:
        return iter(list(self._keys))

    def __len__(self) -> int:
        return len(self._keys)

    # ------------------------------------------------------------ reading and writing
    @classmethod
    def fresh(cls, fingerprint: str) -> RunState:
        """The state of a run that has not started: settle phase, t = 0, no checkpoint."""
        return cls(fingerprint=fingerprint)

    @classmethod
    def from_dict(cls, d: Any) -> RunState:
        """The state of a parsed state.json, keys in the file's order. ValueError for anything
        but a JSON object holding every always-present key."""
        if not isinstance(d, dict):
            raise ValueError(f"a state is a JSON object; got {type(d).__name__}")
        missing = [k for k in ALWAYS if k not in d]
        if missing:
            raise ValueError(f"not a run state: no {', '.join(missing)}")
        st = cls(**{k: d[k] for k in ALWAYS})
        keys: dict[str, None] = {}
        for k, v in d.items():
            if k in _FIELDS:
                object.__setattr__(st, k, v)
            else:
                st._extra[k] = v
            keys[k] = None
        object.__setattr__(st, "_keys", keys)
        return st

    def to_dict(self) -> dict[str, Any]:
        """The state as state.json holds it (a shallow copy, keys in their recorded order)."""
        return {k: self[k] for k in self._keys}

    def copy(self) -> RunState:
        """A shallow copy (nested lists and dicts shared, as ``dict(state)`` would)."""
        return RunState.from_dict(self.to_dict())

    @classmethod
    def read(cls, path: str | os.PathLike) -> RunState:
        """The state in ``path``. OSError if unreadable, ValueError if not a state (`from_dict`)."""
        return cls.from_dict(json.loads(Path(path).read_text()))

    def write(self, path: str | os.PathLike) -> None:
        """Write the state to ``path`` atomically (strict JSON, indent 2, final newline)."""
        atomic_write_json(path, self.to_dict())


_NAMES = [f.name for f in fields(RunState)]
_FIELDS = frozenset(_NAMES)
#: Keys every state has, in the order a fresh state writes them.
ALWAYS = tuple(_NAMES[: _NAMES.index("import_state")])
#: Keys a state records when the run first gets there.
OPTIONAL = tuple(_NAMES[len(ALWAYS):])
