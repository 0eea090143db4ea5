"""No tracker reference in anything a user reads: report strings, code, docstrings, scene files.

Findings and reasons belong in the text itself; "issue 13.4" means nothing to a reader of the
report or of the code."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PATTERN = re.compile(r"\bissues? \d+(\.\d+)?\b", re.I)
TREES = ("continuum", "harness", "validation", "yade_scripts", "benchmarks", "scripts", "tests")


def _files():
    for tree in TREES:
        for f in (ROOT / tree).rglob("*"):
            if f.suffix in (".py", ".toml", ".in", ".sh") and "results" not in f.parts and f.is_file():
                yield f
    yield ROOT / "README.md"


@pytest.mark.parametrize("path", list(_files()), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_tracker_reference(path):
    text = path.read_text(errors="replace")
    if path.name == "test_no_tracker_refs.py":
        return
    hits = [m.group(0) for m in PATTERN.finditer(text)]
    assert not hits, f"{path.relative_to(ROOT)}: {hits[:3]}"


def test_the_pattern_catches_what_it_should():
    assert PATTERN.search("(issue 13.4)") and PATTERN.search("issues 11–14") and not PATTERN.search("tissue 3")
