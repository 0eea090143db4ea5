"""The pack-growth benchmark on a throw-away repository with known contents."""

import json
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_pack_growth as bpg  # noqa: E402


def git(repo, *a):
    env = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t"}
    return subprocess.run(["git", "-C", str(repo), *a], check=True, capture_output=True, env=env).stdout.decode().strip()


def test_a_commit_that_changes_nothing_adds_no_blob_and_a_new_file_adds_its_compressed_size(tmp_path):
    repo = tmp_path / "r"
    repo.mkdir()
    git(repo, "init", "-q")
    (repo / "validation/results/report_paper").mkdir(parents=True)
    (repo / "validation/results/report_paper/index.html").write_text("<p>a</p>\n")
    git(repo, "add", "-A")
    git(repo, "commit", "-qm", "one")
    a = git(repo, "rev-parse", "HEAD")
    git(repo, "commit", "-q", "--allow-empty", "-m", "rebuild that changes nothing")
    b = git(repo, "rev-parse", "HEAD")
    blob = os.urandom(20000)  # incompressible: its zlib size is about its size
    (repo / "validation/results/resume_bundle").mkdir(parents=True)
    (repo / "validation/results/resume_bundle/ck.tar").write_bytes(blob)
    git(repo, "add", "-A")
    git(repo, "commit", "-qm", "bundle")
    c = git(repo, "rev-parse", "HEAD")
    same = bpg.pack_growth(repo, a, b)
    assert same["commits"] == 1 and same["by_area"] == {}
    assert same["thin_pack_bytes"] < 400  # header, one commit, no tree or blob of new content
    grew = bpg.pack_growth(repo, b, c)
    rec = grew["by_area"]["resume bundle"]
    assert rec["blobs"] == 1 and rec["bytes"] == 20000 and 20000 <= rec["zlib_bytes"] < 20200
    assert 20000 < grew["thin_pack_bytes"] < 21000
    out = tmp_path / "pg.json"
    assert bpg.main(["--repo", str(repo), "--out", str(out), "--label", "x", b, c]) == 0
    assert json.loads(out.read_text())["runs"][0]["label"] == "x"
