"""What identifies a committed DEM entry: the run's identity (its provenance without the commit) and
the hash of the coarse-graining code that made its profiles, together the key its manifest
records (`validation.cache` format).
"""

from __future__ import annotations

from typing import Any


from ..cache import module_code_hash, stage_key


#: Provenance fields that identify a DEM run (not ``code_version``: it changes with every commit).
RUN_IDENTITY = ("effective_scenario_sha256", "script_sha256", "contact", "engine", "engine_version", "seeds",
                "steps", "t_end", "status")


#: The entry point of the coarse-graining this module runs (its code is part of the key).
CG_MODULE = "harness.coarse_grain"


def run_identity(prov: dict[str, Any]) -> dict[str, Any]:
    """What identifies a finished run, from its provenance."""
    return {k: prov.get(k) for k in RUN_IDENTITY}


def cg_code() -> str:
    """Hash of the coarse-graining code (see `validation.cache.module_code_hash`)."""
    return module_code_hash(CG_MODULE)


def entry_key(prov: dict[str, Any], cg: str | None = None) -> str:
    """Key of the DEM stage for the run behind ``prov``: its identity and the CG code."""
    return stage_key(run=run_identity(prov), cg_code=cg or cg_code())


def combined_cg_code(parts, with_snapshots: bool) -> str:
    """The CG code of profiles combined from partial averages (each carries the code that made
    it) and, with ``with_snapshots``, snapshots coarse-grained now: that code when all agree, else
    ``mixed:`` and the sorted codes (so the report labels the entry as made by an earlier CG)."""
    codes = {str(c.meta().get("cg_code") or "unknown") for c in parts}
    if with_snapshots or not parts:
        codes.add(cg_code())
    return codes.pop() if len(codes) == 1 else "mixed:" + ",".join(sorted(codes))
