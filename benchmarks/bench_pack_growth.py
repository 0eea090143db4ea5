"""What a change adds to the repository's pack: the bytes of a thin pack of the commits in a range.

A clone or a push of ``A..B`` transfers a thin pack of the objects reachable from B and not from
A, delta-compressed against what A already has (`git pack-objects --revs --thin`). Its size is
what those commits add to every clone's history. This script measures it for named ranges and
splits it by top-level area of the tree (the report, the resume bundle, the DEM entries, code),
each area's share being its new blobs' compressed size (zlib, as git stores a loose object) —
a split that sums to more than the thin pack where blobs delta against older versions.

    .venv/bin/python benchmarks/bench_pack_growth.py --label "report rebuild" A B [--label … C D]

Results are appended to ``benchmarks/results/pack_growth.json`` (one record per range, with the
commits and the command). A range whose commits change nothing adds (close to) nothing: the pack
of an empty range is git's fixed header and trailer (32 bytes).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "pack_growth.json"

#: Areas of the tree, by path prefix (first match wins); everything else is "code and docs".
AREAS = (("validation/results/report_", "report"), ("validation/results/resume_bundle/", "resume bundle"),
         ("validation/results/dem_", "DEM entries"), ("validation/results/variants/", "DEM entries"),
         ("validation/results/", "other results"), ("benchmarks/results/", "benchmark results"),
         ("docs/", "code and docs"))


def _git(repo: Path, *args: str, stdin: bytes | None = None) -> bytes:
    return subprocess.run(["git", "-C", str(repo), *args], input=stdin, capture_output=True, check=True).stdout


def area_of(path: str) -> str:
    """The area a repository path belongs to.

    >>> area_of("validation/results/report_paper/index.html"), area_of("harness/dem/cost.py")
    ('report', 'code and docs')
    """
    for prefix, name in AREAS:
        if path.startswith(prefix):
            return name
    return "code and docs"


def pack_growth(repo: Path, a: str, b: str) -> dict:
    """Thin-pack bytes of ``a..b`` and the new blobs' compressed bytes by area."""
    a_sha = _git(repo, "rev-parse", a).decode().strip()
    b_sha = _git(repo, "rev-parse", b).decode().strip()
    pack = _git(repo, "pack-objects", "--revs", "--thin", "--stdout", "-q", stdin=f"{b_sha}\n^{a_sha}\n".encode())
    objs = [ln.partition(" ") for ln in _git(repo, "rev-list", "--objects", f"{a_sha}..{b_sha}").decode().splitlines()]
    named = [(sha, path) for sha, _, path in objs if path]  # not the commits and root trees
    types = _git(repo, "cat-file", "--batch-check=%(objecttype)",
                 stdin="".join(f"{sha}\n" for sha, _ in named).encode()).decode().split()
    by_area: dict[str, dict[str, int]] = {}
    for (sha, path), kind in zip(named, types):
        if kind != "blob":
            continue
        raw = _git(repo, "cat-file", "blob", sha)
        rec = by_area.setdefault(area_of(path), {"blobs": 0, "bytes": 0, "zlib_bytes": 0})
        rec["blobs"] += 1
        rec["bytes"] += len(raw)
        rec["zlib_bytes"] += len(zlib.compress(raw))
    n_commits = len(_git(repo, "rev-list", f"{a_sha}..{b_sha}").decode().split())
    return {"from": a_sha, "to": b_sha, "commits": n_commits, "thin_pack_bytes": len(pack), "by_area": by_area}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ranges", nargs="+", help="pairs A B (commits); each pair is one range A..B")
    ap.add_argument("--label", action="append", default=[], help="one label per range, in order")
    ap.add_argument("--repo", type=Path, default=ROOT)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_intermixed_args(argv)
    if len(args.ranges) % 2:
        ap.error("ranges: give commits in pairs A B")
    pairs = list(zip(args.ranges[::2], args.ranges[1::2]))
    labels = args.label + [f"{a}..{b}" for a, b in pairs[len(args.label):]]
    old = json.loads(args.out.read_text()) if args.out.exists() else {"runs": []}
    for (a, b), label in zip(pairs, labels):
        rec = {"label": label, **pack_growth(args.repo, a, b),
               "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
               "command": "benchmarks/bench_pack_growth.py " + " ".join(sys.argv[1:] if argv is None else argv)}
        old["runs"].append(rec)
        print(f"{label}: {rec['commits']} commit(s), thin pack {rec['thin_pack_bytes']:,} bytes; "
              + "; ".join(f"{k} {v['blobs']} blob(s) {v['zlib_bytes']:,} B" for k, v in sorted(rec["by_area"].items())))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(old, indent=1) + "\n")
    tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
