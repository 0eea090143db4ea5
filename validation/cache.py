"""Content-addressed cache of pipeline stages, written so that an interrupted run loses nothing.

Layout: ``<root>/<scenario>/<stage>/`` holds the stage's files and a ``manifest.json`` written
*last* (atomically): it records the stage key (a hash of the inputs and of the code that
produced the stage) and a SHA-256 of every file. An entry counts only if its manifest parses,
its key matches and every file's checksum matches — so a run killed mid-stage, a stale entry
after a code change, and a corrupted file are all recomputed, never reused.

>>> import tempfile, pathlib
>>> c = Cache(tempfile.mkdtemp())
>>> k = stage_key(scenario="en0.5-th26", route="algebraic")
>>> c.get("en0.5-th26", "algebraic", k) is None
True
>>> _ = c.put("en0.5-th26", "algebraic", k, {"status": "ok"}, {"profile.csv": "z,nu\\n1,0.5\\n"})
>>> c.get("en0.5-th26", "algebraic", k)["payload"]
{'status': 'ok'}
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path
from typing import Any

from continuum.result import _json_clean, atomic_write_text

REPO = Path(__file__).resolve().parents[1]


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def code_hash(*rel_paths: str) -> str:
    """SHA-256 over the Python sources under the given repo-relative paths (files or folders)."""
    h = hashlib.sha256()
    for rel in rel_paths:
        p = REPO / rel
        files = sorted(p.rglob("*.py")) + sorted(p.rglob("*.tmpl")) if p.is_dir() else [p]
        for f in files:
            if f.exists() and "__pycache__" not in f.parts:
                h.update(str(f.relative_to(REPO)).encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:16]


def stage_key(**parts: Any) -> str:
    """Key of a stage from its inputs (JSON-serialisable values)."""
    return _sha(json.dumps(_json_clean(parts), sort_keys=True, default=str).encode())[:24]


class Cache:
    """Stage results under ``root``; see the module docstring for the integrity rules."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def dir(self, scenario: str, stage: str) -> Path:
        return self.root / scenario / stage

    def get(self, scenario: str, stage: str, key: str) -> dict[str, Any] | None:
        """The manifest (with ``payload`` and ``files``) if the entry is complete and intact."""
        d = self.dir(scenario, stage)
        try:
            man = json.loads((d / "manifest.json").read_text())
            if man.get("key") != key:
                return None
            for name, digest in man.get("files", {}).items():
                if _sha((d / name).read_bytes()) != digest:
                    return None
            return man
        except (OSError, ValueError, TypeError, AttributeError):
            return None

    def status(self, scenario: str, stage: str, key: str) -> str:
        """"hit", "missing", "stale" (other key) or "corrupt" (unreadable or checksum mismatch)."""
        d = self.dir(scenario, stage)
        if not (d / "manifest.json").exists():
            return "missing"
        try:
            man = json.loads((d / "manifest.json").read_text())
        except (OSError, ValueError):
            return "corrupt"
        if man.get("key") != key:
            return "stale"
        return "hit" if self.get(scenario, stage, key) is not None else "corrupt"

    def put(
        self, scenario: str, stage: str, key: str, payload: dict[str, Any], files: dict[str, str] | None = None
    ) -> Path:
        """Write ``files`` (name → text) then the manifest; returns the stage directory."""
        d = self.dir(scenario, stage)
        if (d / "manifest.json").exists():
            (d / "manifest.json").unlink()  # invalidate first: a crash below leaves no valid entry
        d.mkdir(parents=True, exist_ok=True)
        digests = {}
        for name, text in (files or {}).items():
            atomic_write_text(d / name, text)
            digests[name] = _sha((d / name).read_bytes())
        man = {"key": key, "payload": _json_clean(payload), "files": digests}
        atomic_write_text(d / "manifest.json", json.dumps(man, indent=2) + "\n")
        return d

    def clear(self, scenario: str, stage: str | None = None) -> None:
        target = self.dir(scenario, stage) if stage else self.root / scenario
        shutil.rmtree(target, ignore_errors=True)
