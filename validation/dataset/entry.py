"""Reading a committed DEM entry back (`load_entry`, `entry_of`, `list_entries`): an `Entry` is
returned only if its manifest verifies; a changed byte is a `CorruptEntry` with the file named.
The oldest ``dem_quick/<scenario>/`` layout (records of three YADE runs, no profiles) stays
readable, without profiles.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from harness import layout

from ..cache import read_manifest, sha256_bytes
from .files import RESULTS_DIR, SERIES_FILE, entry_dir, read_profiles


@dataclass


class Entry:
    """One committed DEM run: its records and (unless legacy) its coarse-grained profiles."""

    path: Path
    scenario: str
    engine: str
    fidelity: str
    provenance: dict[str, Any]
    status: dict[str, Any]
    profiles: dict[str, pd.DataFrame] = field(default_factory=dict)
    key: str | None = None
    cg_code: str | None = None
    legacy: bool = False

    @functools.cached_property
    def energy(self) -> pd.DataFrame | None:
        p = self.path / "energy.csv"
        return pd.read_csv(p) if p.exists() else None

    @functools.cached_property
    def series(self) -> dict[str, np.ndarray] | None:
        """The window's per-snapshot slab profiles (`SERIES_FILE`), for entries exported since they are kept."""
        p = self.path / SERIES_FILE
        if not p.exists():
            return None
        with np.load(p) as f:
            return {k: f[k] for k in f.files}


def _legacy_dir(results_root: Path, fidelity: str, engine: str, scenario: str) -> Path | None:
    """``dem_<fidelity>/<scenario>/`` of the first committed runs (no engine level, no profiles)."""
    d = layout.legacy_entry_dir(results_root, fidelity, scenario)
    try:
        prov = json.loads((d / "provenance.json").read_text())
    except (OSError, ValueError):
        return None
    return d if prov.get("engine", "yade") == engine else None


class CorruptEntry(ValueError):
    """A committed entry whose files do not match its manifest (the message names them)."""


def manifest_problems(d: str | Path) -> list[str]:
    """What is wrong with the manifest of entry ``d``: each listed file missing or with another
    sha256 than recorded, or the manifest unreadable; [] for an intact entry."""
    d = Path(d)
    try:
        man = json.loads((d / "manifest.json").read_text())
        files = dict(man.get("files", {}))
    except (OSError, ValueError, TypeError, AttributeError) as exc:
        return [f"{d / 'manifest.json'}: unreadable ({type(exc).__name__}: {exc})"]
    out = []
    for name, digest in sorted(files.items()):
        try:
            got = sha256_bytes((d / name).read_bytes())
        except OSError:
            out.append(f"{d / name}: missing (listed in manifest.json)")
            continue
        if got != digest:
            out.append(f"{d / name}: sha256 {got[:12]}... differs from manifest.json's {str(digest)[:12]}...")
    return out


def load_entry(results_root: str | Path, fidelity: str, engine: str, scenario: str,
               strict: bool = False) -> Entry | None:
    """The committed entry of (fidelity, engine, scenario) if present and intact, else None.

    An entry with a manifest that its files do not match is not used; with ``strict`` that raises
    `CorruptEntry` naming each file and its checksum instead of returning None."""
    d = entry_dir(results_root, fidelity, engine, scenario)
    man = read_manifest(d) if (d / "manifest.json").exists() else None
    if man is None and strict and (d / "manifest.json").exists():
        problems = manifest_problems(d)
        raise CorruptEntry(f"corrupt DEM entry {d}: " + "; ".join(problems or ["manifest does not verify"]))
    if man is not None:
        pay = man.get("payload", {})
        try:
            prov = json.loads((d / "provenance.json").read_text())
            status = json.loads((d / "status.json").read_text())
            profiles = read_profiles(d)
        except (OSError, ValueError, pd.errors.ParserError):
            return None
        return Entry(d, scenario, engine, fidelity, prov, status, profiles, man.get("key"), pay.get("cg_code"))
    legacy = _legacy_dir(Path(results_root), fidelity, engine, scenario)
    if legacy is None:
        return None
    try:
        prov = json.loads((legacy / "provenance.json").read_text())
        status = json.loads((legacy / "status.json").read_text())
    except (OSError, ValueError):
        return None
    return Entry(legacy, scenario, engine, fidelity, prov, status, legacy=True)


def entry_of(results_root: str | Path, fidelity: str, engine: str, sc) -> tuple[Entry | None, str | None]:
    """(entry, None) when the committed entry filed under ``sc.id`` is a run of the scene ``sc`` as
    the level ``fidelity`` runs it; (None, why) when it ran another scene (e.g. another base:
    an entry is evidence only about the scene it simulated, `Scenario.dem_mismatch`); (None, None)
    when there is no intact entry. An entry whose provenance records no effective scenario (the
    oldest layout) is taken as filed."""
    from harness.dem import fidelity as fid

    e = load_entry(results_root, fidelity, engine, sc.id)
    if e is None:
        d = entry_dir(results_root, fidelity, engine, sc.id)
        problems = manifest_problems(d) if (d / "manifest.json").exists() else []
        if problems:  # present but corrupt: say so, instead of reporting "no DEM data"
            return None, (f"the committed entry {d} does not match its manifest and is not used: "
                          + "; ".join(problems[:3]))
        return None, None
    ran = e.provenance.get("effective_scenario")
    if not ran or not hasattr(sc, "dem_mismatch"):  # unrecorded, or not a scene object: nothing to check
        return e, None
    try:
        want = fid.get(fidelity).apply(sc)
    except (KeyError, ValueError):
        want = sc
    diff = want.dem_mismatch(ran)
    if diff:
        return None, (f"the committed entry {e.path} ran another scene than {sc.id} at {fidelity} "
                      f"({'; '.join(diff)}): not used")
    return e, None


def list_entries(results_root: str | Path = RESULTS_DIR) -> list[tuple[str, str, str]]:
    """(fidelity, engine, scenario) of every committed entry, legacy layout included."""
    out = set()
    for lev in sorted(Path(results_root).glob("dem_*")):
        fid = lev.name[4:]
        for p in lev.glob("*/*/provenance.json"):
            out.add((fid, p.parent.parent.name, p.parent.name))
        for p in lev.glob("*/provenance.json"):
            try:
                eng = json.loads(p.read_text()).get("engine", "yade")
            except (OSError, ValueError):
                continue
            out.add((fid, eng, p.parent.name))
    return sorted(out)
