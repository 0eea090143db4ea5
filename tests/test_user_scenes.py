"""A researcher's own scene: template, a directory of one's own, one bad file among good ones,
nearest-name suggestions. Units d = ρ_p = g = 1."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import pytest

from harness import scenarios as scn


def _harness(*args, env_dir=None, check=False, timeout=600):
    import os

    env = dict(os.environ)
    if env_dir is not None:
        env[scn.USER_SCENARIOS_ENV] = str(env_dir)
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True, env=env,
                          check=check, timeout=timeout)


def test_the_template_is_a_valid_scene():
    sc = scn.from_dict(tomllib.loads(scn.TEMPLATE))
    assert sc.id == "en0.8-th25" and sc.en == 0.8 and not sc.sidewalls
    # every documented key is accepted (the template names each table's keys)
    data = tomllib.loads(scn.TEMPLATE.replace("# [sidewalls]", "[sidewalls]").replace("# mu_wall", "mu_wall")
                         .replace("# mu_w_effective", "mu_w_effective")
                         .replace("n_flowing = 3500", "n_flowing = 3000"))  # the walls' lattice holds fewer
    assert scn.from_dict(data).sidewalls


def test_a_user_directory_is_listed_with_its_source(tmp_path, monkeypatch):
    (tmp_path / "en0.8-th25.toml").write_text(scn.TEMPLATE)
    monkeypatch.setenv(scn.USER_SCENARIOS_ENV, str(tmp_path))
    ids = {s.id: s for s in scn.load_all()}
    assert "en0.8-th25" in ids and "en0.7-th26" in ids
    assert ids["en0.8-th25"].source == str(tmp_path / "en0.8-th25.toml")
    assert scn.get("en0.8-th25").en == 0.8
    out = _harness("scenarios", "--json", env_dir=tmp_path, check=True)
    rows = {r["id"]: r for r in json.loads(out.stdout)}
    assert rows["en0.8-th25"]["kind"] == "beyond the paper" and rows["en0.7-th26"]["kind"] == "paper"
    assert rows["en0.8-th25"]["source"].endswith("en0.8-th25.toml")


def test_one_bad_file_among_good_ones_is_reported_and_skipped(tmp_path, monkeypatch):
    (tmp_path / "en0.8-th25.toml").write_text(scn.TEMPLATE)
    (tmp_path / "broken.toml").write_text(scn.TEMPLATE.replace('id = "en0.8-th25"', 'id = "broken"')
                                         .replace("theta = 25.0", "theta = 95.0"))
    monkeypatch.setenv(scn.USER_SCENARIOS_ENV, str(tmp_path))
    errors: list[str] = []
    ids = {s.id for s in scn.load_all(errors=errors)}
    assert "en0.8-th25" in ids and "broken" not in ids and len(ids) == 28
    assert len(errors) == 1 and "theta" in errors[0] and "0 < theta < 90" in errors[0]
    with pytest.raises(ValueError):  # strict loading still raises
        scn.load_all()
    # named explicitly, the bad scene is an error with its own message, not "unknown"
    with pytest.raises(ValueError, match="0 < theta < 90"):
        scn.get("broken")
    r = _harness("scenarios", env_dir=tmp_path)
    assert r.returncode == 2 and "en0.8-th25" in r.stdout and "broken.toml" in r.stderr


def test_nearest_names_are_suggested():
    with pytest.raises(ValueError, match="did you mean 'en0.7-th2[468]'"):
        scn.get("en0.7-th2")
    bad = tomllib.loads(scn.TEMPLATE)
    bad["thetta"] = bad.pop("theta")
    with pytest.raises(ValueError, match="did you mean 'theta'"):
        scn.from_dict(bad)


def test_variants_are_runnable_by_id():
    v = scn.get("en0.7-th26-base180")
    assert v.n_base == 180 and "/variants/" in v.source
    assert v.id not in {s.id for s in scn.load_all()}  # not a scene of the sweep's matrix


def test_version_names_the_installed_source():
    r = _harness("--version", check=True)
    assert "ekt-harness" in r.stdout and str(scn.SCENARIO_DIR) in r.stdout


def test_no_steady_state_with_the_printed_top_points_to_closures_that_have_states():
    from continuum.model import EKTModel
    from harness.commands.solve import closures_with_states

    hint = closures_with_states(EKTModel(en=0.7, theta_deg=26.0), "bvp")
    assert hint and "--top full_pressure" in hint  # the committed maps: full_pressure is steady there
    assert closures_with_states(EKTModel(en=0.7, theta_deg=26.5), "bvp") is None  # not a mapped case


@pytest.mark.slow
def test_a_user_scene_round_trip_with_the_real_engine(tmp_path):
    """Template → a directory of one's own → listed with its source → a LAMMPS smoke run →
    `harness validate ID` → the report leads with it ("This run"), and no claim is decided by it.
    Real LAMMPS; ~3 min."""
    import shutil

    if shutil.which("lmp") is None:
        pytest.skip("LAMMPS (lmp) not installed")
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    text = (scn.TEMPLATE.replace("n_flowing = 3500", "n_flowing = 400").replace("lx = 20.0", "lx = 5.0")
            .replace("ly = 10.0", "ly = 5.0").replace("n_base = 130", "n_base = 20"))
    (scenes / "en0.8-th25.toml").write_text(text)
    r = _harness("scenarios", env_dir=scenes, check=True)
    assert "en0.8-th25" in r.stdout and str(scenes / "en0.8-th25.toml") in r.stdout
    r = _harness("run", "en0.8-th25", "--fidelity", "smoke", "--engine", "lammps", "--root", str(tmp_path / "runs"),
                 "--json", "--quiet", env_dir=scenes)
    assert r.returncode == 0, r.stderr[-2000:]
    out = tmp_path / "report"
    r = _harness("validate", "en0.8-th25", "--fidelity", "smoke", "--engine", "lammps", "--dem-root",
                 str(tmp_path / "runs"), "--cache", str(tmp_path / "cache"), "--out", str(out), "--no-existence",
                 "--no-cost", "--routes", "algebraic", "bvp", "--json", env_dir=scenes)
    assert r.returncode == 0, r.stderr[-2000:]
    html = (out / "index.html").read_text()
    first = html.index("<h2 id='s0'>")
    assert html[first:first + 40].endswith("This run</h2>") or "This run" in html[first:first + 40]
    assert "en0.8-th25" in html[first:html.index("<h2 id='s1'>")]
    claims = json.loads((out / "claims.json").read_text())
    assert all("en0.8-th25" not in c["evidence"] for c in claims)


def test_the_runs_core_values_name_their_estimator():
    from harness.dem.run import RunResult, slab_labelled

    core = slab_labelled({"u_b": 1.09, "T_core": 0.0977})
    assert core["u_b"] == core["slab_u_b"] == 1.09 and core["slab_T_core"] == 0.0977  # added, not renamed
    assert core["estimator"].startswith("slab")
    assert RunResult("ok", "x", core=core).to_dict()["core"]["slab_u_b"] == 1.09
    assert slab_labelled({}) == {}
