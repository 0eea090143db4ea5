"""Mutation score of the formula modules: mutmut (PyPI) plants small errors (a changed constant,
operator, comparison, argument) one at a time and runs the tests that cover the mutated
function; a mutant is *killed* when a test fails. Not part of the test suite: a benchmark.

Modules and the tests run against them (the default suite's files that exercise each module):
see `GROUPS`. Run from the repository root:

    .venv/bin/pip install mutmut && .venv/bin/python benchmarks/bench_mutation.py [--children 2]

It clones the working tree's HEAD into a scratch directory (mutmut rewrites the sources it
mutates there), runs ``mutmut run`` per group and writes ``benchmarks/results/mutation.json``:
per module the mutants, killed, survived, not covered by any selected test ("no tests"), timeouts,
the score killed / (killed + survived + no tests) and the surviving mutants' names (``mutmut show
NAME`` in the scratch clone prints one).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GROUPS = {
    "continuum/constitutive.py": ["tests/test_constitutive_oracle.py", "tests/test_constitutive.py"],
    "continuum/boundary.py": ["tests/test_richman_oracle.py", "tests/test_boundary.py"],
    "continuum/algebraic.py": ["tests/test_algebraic.py"],
    "harness/cg/fields.py": ["tests/test_coarse_grain.py", "tests/test_boundary_values.py"],
    "harness/energy_budget.py": ["tests/test_energy_budget.py"],
    "harness/top_layer.py": ["tests/test_top_layer.py"],
    "harness/dem/steady.py": ["tests/test_steady.py"],
}


def run_group(module: str, tests: list[str], children: int, work: Path, mutmut: str) -> dict:
    clone = work / module.replace("/", "_")
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    with open(clone / "pyproject.toml", "a") as fh:
        fh.write("\n[tool.mutmut]\n"
                 f"paths_to_mutate = [{json.dumps(module)}]\n"
                 f"tests_dir = {json.dumps(tests)}\n"
                 'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q", "-x", "-m", "not slow"]\n'
                 # the packages whole beside the mutated file (else a partial copy of a package
                 # shadows the installed one and the tests cannot import it)
                 'also_copy = ["harness", "continuum", "validation", "yade_scripts"]\n')
    t0 = time.time()
    subprocess.run([mutmut, "run", "--max-children", str(children)], cwd=clone, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, timeout=4 * 3600)
    wall = time.time() - t0
    out = subprocess.run([mutmut, "results", "--all", "true"], cwd=clone, capture_output=True, text=True).stdout
    status: dict[str, str] = {}
    for line in out.splitlines():
        m = re.match(r"\s*(\S+): (.+)$", line)
        if m:
            status[m.group(1)] = m.group(2).strip()
    counts: dict[str, int] = {}
    for s in status.values():
        counts[s] = counts.get(s, 0) + 1
    killed_total, survived = counts.get("killed", 0), counts.get("survived", 0)
    no_tests, timeout = counts.get("no tests", 0), counts.get("timeout", 0)
    total = len(status)
    return {"module": module, "tests": tests, "mutants": total, "killed": killed_total, "survived": survived,
            "no_tests": no_tests, "timeouts": timeout, "wall_s": wall,
            "score": killed_total / total if total else None,
            "score_covered": killed_total / (killed_total + survived) if killed_total + survived else None,
            "survivors": sorted(k for k, v in status.items() if v == "survived"),
            "not_covered": sorted(k for k, v in status.items() if v == "no tests")}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--children", type=int, default=1)
    ap.add_argument("--only", nargs="*", default=None, help="modules (keys of GROUPS) to run")
    args = ap.parse_args()
    mutmut = shutil.which("mutmut") or str(Path(sys.executable).with_name("mutmut"))
    version = subprocess.run([sys.executable, "-m", "pip", "show", "mutmut"], capture_output=True, text=True).stdout
    version = next((ln.split(":", 1)[1].strip() for ln in version.splitlines() if ln.startswith("Version")), None)
    rows = []
    with tempfile.TemporaryDirectory(prefix="mutation.") as tmp:
        for module, tests in GROUPS.items():
            if args.only and module not in args.only:
                continue
            r = run_group(module, tests, args.children, Path(tmp), mutmut)
            print(f"{module:28s} {r['mutants']:4d} mutants: {r['killed']} killed, {r['survived']} survived, "
                  f"{r['no_tests']} not covered, {r['timeouts']} timeouts ({r['wall_s']:.0f} s)", flush=True)
            rows.append(r)
    out = ROOT / "benchmarks" / "results" / "mutation.json"
    old = json.loads(out.read_text()) if out.exists() else {}
    keep = {r["module"]: r for r in old.get("modules", [])}
    keep.update({r["module"]: r for r in rows})
    doc = {"benchmark": "mutation score of the formula modules (mutmut)", "mutmut": version,
           "command": ".venv/bin/python benchmarks/bench_mutation.py --children N",
           "score": "killed / all mutants (not covered and surviving count against it); score_covered: "
                    "killed / (killed + survived)", "modules": [keep[m] for m in GROUPS if m in keep]}
    out.write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
