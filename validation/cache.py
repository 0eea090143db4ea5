"""Content-addressed cache of pipeline stages, written so that an interrupted run loses nothing.

Layout: ``<root>/<scenario>/<stage>/`` holds the stage's files and a ``manifest.json`` written
*last* (atomically): it records the stage key (a hash of the inputs and of the code that
produced the stage) and a SHA-256 of every file. An entry counts only if its manifest parses,
its key matches and every file's checksum matches — so a run killed mid-stage, a stale entry
after a code change, and a corrupted file are all recomputed, never reused. The same manifest
format makes a committed DEM data set entry (`validation.dataset`) verifiable.

The code part of a key is `module_code_hash`: a hash of the modules a stage actually runs (the
named modules and every in-project module they import, transitively), taken over their syntax
trees without docstrings, so editing a docstring or an unrelated module keeps the cache.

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

import ast
import functools
import hashlib
import json
from pathlib import Path
from typing import Any, Iterable

from continuum.fileio import atomic_write_text, json_clean

REPO = Path(__file__).resolve().parents[1]
#: Top-level packages of this project: imports of anything else are not part of a code hash.
PROJECT_PACKAGES = ("continuum", "harness", "validation")


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _module_file(name: str, root: Path) -> Path | None:
    base = root.joinpath(*name.split("."))
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def _imports(tree: ast.AST, name: str, is_pkg: bool, root: Path) -> set[str]:
    """In-project modules imported anywhere in ``tree`` (function-level imports included)."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            cands = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = name.split(".") if is_pkg else name.split(".")[:-1]
                parts = parts[: len(parts) - (node.level - 1)]
                mod = ".".join(parts + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            cands = [f"{mod}.{a.name}" for a in node.names] + [mod]
        else:
            continue
        for c in cands:
            while c and _module_file(c, root) is None:
                c = c.rpartition(".")[0]
            if c and c.split(".")[0] in PROJECT_PACKAGES:
                out.add(c)
    return out


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


@functools.lru_cache(maxsize=4096)
def _parsed(text: str, name: str, is_pkg: bool, root: str) -> tuple[tuple[str, ...], str]:
    """(imports, digest of the docstring-free syntax tree) of one module's source. Memoised on
    the source text itself, so it is exactly what parsing the file now gives."""
    tree = ast.parse(text)
    imports = tuple(sorted(_imports(tree, name, is_pkg, Path(root))))
    digest = sha256_bytes(ast.dump(_strip_docstrings(tree), include_attributes=False).encode())
    return imports, digest


def _file_info(f: Path, name: str, root: Path) -> tuple[tuple[str, ...], str]:
    return _parsed(f.read_text(), name, f.name == "__init__.py", str(root))


def module_closure(modules: Iterable[str], root: str | Path = REPO) -> dict[str, Path]:
    """The named modules and every in-project module they import, transitively: name → file."""
    root = Path(root)
    todo, seen = list(modules), {}
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        f = _module_file(m, root)
        if f is None:
            continue
        seen[m] = f
        todo += [i for i in _file_info(f, m, root)[0] if i not in seen]
        # A module's package __init__ runs when it is imported: it is part of the code too.
        parent = m.rpartition(".")[0]
        if parent:
            todo.append(parent)
    return dict(sorted(seen.items()))


def module_code_hash(*modules: str, root: str | Path = REPO) -> str:
    """Hash of the code a stage runs: `module_closure` of ``modules``, docstrings and comments excluded."""
    h = hashlib.sha256()
    for name, f in module_closure(modules, root).items():
        h.update(name.encode())
        h.update(_file_info(f, name, Path(root))[1].encode())
    return h.hexdigest()[:16]


def stage_key(**parts: Any) -> str:
    """Key of a stage from its inputs (JSON-serialisable values)."""
    return sha256_bytes(json.dumps(json_clean(parts), sort_keys=True, default=str).encode())[:24]


def read_manifest(d: str | Path, key: str | None = None) -> dict[str, Any] | None:
    """The manifest of directory ``d`` if it parses, its key matches (unless ``key`` is None) and
    every file it lists has its recorded SHA-256; else None."""
    d = Path(d)
    try:
        man = json.loads((d / "manifest.json").read_text())
        if key is not None and man.get("key") != key:
            return None
        for name, digest in man.get("files", {}).items():
            if sha256_bytes((d / name).read_bytes()) != digest:
                return None
        return man
    except (OSError, ValueError, TypeError, AttributeError):
        return None


def write_manifest(d: str | Path, key: str, payload: dict[str, Any], names: Iterable[str]) -> dict[str, Any]:
    """Checksum the files ``names`` of ``d`` and write its manifest (atomically, last)."""
    d = Path(d)
    man = {"key": key, "payload": json_clean(payload),
           "files": {n: sha256_bytes((d / n).read_bytes()) for n in sorted(names)}}
    atomic_write_text(d / "manifest.json", json.dumps(man, indent=2) + "\n")
    return man


class Cache:
    """Stage results under ``root``; see the module docstring for the integrity rules."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def dir(self, scenario: str, stage: str) -> Path:
        return self.root / scenario / stage

    def get(self, scenario: str, stage: str, key: str) -> dict[str, Any] | None:
        """The manifest (with ``payload`` and ``files``) if the entry is complete and intact."""
        return read_manifest(self.dir(scenario, stage), key)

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
        for name, text in (files or {}).items():
            atomic_write_text(d / name, text)
        write_manifest(d, key, payload, (files or {}).keys())
        return d
