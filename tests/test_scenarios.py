"""Scenario files: the paper's cases, strict validation, the CLI listing, the EKTModel mapping."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness import scenarios as sc_mod
from harness.dem import fidelity as fid_mod

PAPER_IDS = {f"en{en}-th{th}{suffix}" for en in (0.5, 0.6, 0.7) for th in (24, 26, 28)
             for suffix in ("", "-walls", "-walls10x22")}

GOOD = """
id = "{id}"
en = 0.5
theta = 26.0
[geometry]
lx = 20.0
ly = 10.0
n_flowing = 3500
n_base = 180
"""


def write(tmp_path, text, name="case"):
    p = tmp_path / f"{name}.toml"
    p.write_text(text.replace("{id}", name))
    return p


def test_every_paper_case_is_present_and_valid():
    scs = {s.id: s for s in sc_mod.load_all()}
    assert PAPER_IDS <= set(scs)
    for s in scs.values():
        assert s.en in (0.5, 0.6, 0.7) and s.theta in (24.0, 26.0, 28.0)
        assert s.mu == 0.45


def test_paper_holdups():
    # Sec. 4.1 and 4.2: M = 3500 (pi/6)/200 = 9.16 and 27500 (pi/6)/1980 = 7.27 rho_p d.
    assert sc_mod.get("en0.5-th26").holdup == pytest.approx(9.16, abs=0.005)
    assert sc_mod.get("en0.5-th26-walls").holdup == pytest.approx(7.27, abs=0.005)
    # The reduced sidewall variant keeps the paper's hold-up to one particle in 3056.
    assert sc_mod.get("en0.5-th26-walls10x22").holdup == pytest.approx(7.272, rel=1 / 3000)


def test_model_mapping_follows_effects():
    m = sc_mod.get("en0.7-th24-walls").model()
    assert (m.en, m.theta_deg, m.mu, m.sidewalls, m.l_y, m.z_b, m.mu_w) == (0.7, 24.0, 0.45, True, 66.0, 1.5, 0.15)
    m2 = sc_mod.get("en0.7-th24").model()
    assert not m2.sidewalls and m2.wall_coeff == 0.0
    assert m2.holdup == pytest.approx(3500 * math.pi / 6 / 200)
    frictionless = sc_mod.get("en0.7-th24").with_(mu=0.0)
    assert "friction" not in frictionless.effects() and frictionless.model().mu == 0.0


def test_good_file_loads(tmp_path):
    s = sc_mod.load(write(tmp_path, GOOD))
    assert s.id == "case" and s.effects() == ["bumpy_base", "friction", "stresses"]


@pytest.mark.parametrize(
    "edit, field, needle",
    [
        (("en = 0.5", "en = 1.5"), "en", "0 < en <= 1"),
        (("en = 0.5", "en = 0.0"), "en", "0 < en <= 1"),
        (("theta = 26.0", "theta = 90.0"), "theta", "0 < theta < 90"),
        (("theta = 26.0", "theta = -3.0"), "theta", "0 < theta < 90"),
        (("lx = 20.0", "lx = -20.0"), "geometry.lx", "2 <= lx <= 1000"),
        (("n_flowing = 3500", "n_flowing = 900000"), "geometry.n_flowing", "does not fit"),
        (("n_base = 180", "n_base = 400"), "geometry.n_base", "does not fit"),
        (("n_base = 180", "n_base = -1"), "geometry.n_base", "0 <= n_base"),
        (("n_flowing = 3500", "n_flowing = 3500.5"), "geometry.n_flowing", "integer"),
    ],
)
def test_out_of_range_names_file_field_and_range(tmp_path, edit, field, needle):
    p = write(tmp_path, GOOD.replace(*edit))
    with pytest.raises(ValueError) as exc:
        sc_mod.load(p)
    msg = str(exc.value)
    assert str(p) in msg and field.split(".")[-1] in msg and needle in msg


@pytest.mark.parametrize(
    "text, key",
    [
        ("colour = 'red'\n" + GOOD, "colour"),
        (GOOD.replace("n_base = 180", "n_base = 180\nbumpiness = 2"), "geometry.bumpiness"),
        (GOOD + "[sidewalls]\nmu_wal = 0.3\n", "sidewalls.mu_wal"),
        (GOOD + "[extras]\nx = 1\n", "extras"),
    ],
)
def test_unknown_keys_rejected(tmp_path, text, key):
    p = write(tmp_path, text)
    with pytest.raises(ValueError) as exc:
        sc_mod.load(p)
    assert str(p) in str(exc.value) and repr(key) in str(exc.value) and "allowed keys" in str(exc.value)


def test_id_must_match_file_name(tmp_path):
    p = tmp_path / "other.toml"
    p.write_text(GOOD.replace("{id}", "case"))
    with pytest.raises(ValueError, match="file name stem"):
        sc_mod.load(p)


@settings(max_examples=60, deadline=None)
@given(en=st.floats(-2, 3), theta=st.floats(-100, 200))
def test_validation_property(en, theta):
    """Any (en, theta) either builds a scenario inside the documented ranges or raises ValueError."""
    try:
        s = sc_mod.Scenario(id="p", en=en, theta=theta)
    except ValueError as exc:
        assert not (0 < en <= 1 and 0 < theta < 90), exc
    else:
        assert 0 < s.en <= 1 and 0 < s.theta < 90


@settings(max_examples=40, deadline=None)
@given(lx=st.floats(2, 60), ly=st.floats(2, 60), name=st.sampled_from(fid_mod.ORDER))
def test_fidelity_keeps_holdup(lx, ly, name):
    """Shrinking the tile keeps the hold-up M up to the rounding of one particle."""
    n = int(9.163 * lx * ly / (math.pi / 6))
    s = sc_mod.Scenario(id="p", en=0.6, theta=26.0, lx=lx, ly=ly, lz=300.0, n_flowing=max(n, 1), n_base=0)
    e = fid_mod.get(name).apply(s)
    assert e.lx <= s.lx and e.ly <= s.ly
    assert abs(e.holdup - s.holdup) <= (math.pi / 6) / (e.lx * e.ly) * 0.5 + 1e-12


def test_sidewall_width_never_shrunk():
    s = sc_mod.get("en0.5-th26-walls")
    for name in fid_mod.ORDER:
        assert fid_mod.get(name).apply(s).ly == 66.0


def test_cli_lists_scenarios_as_json():
    out = subprocess.run([sys.executable, "-m", "harness.cli", "scenarios", "--json"], capture_output=True,
                         text=True, check=True).stdout
    rows = json.loads(out)
    ids = {r["id"] for r in rows}
    assert PAPER_IDS <= ids
    for r in rows:
        assert {"id", "en", "theta", "sidewalls", "n_flowing"} <= set(r)
    walls = next(r for r in rows if r["id"] == "en0.6-th28-walls")
    assert walls["sidewalls"] is True and walls["n_flowing"] == 27500


def test_cli_reports_invalid_file(tmp_path):
    write(tmp_path, GOOD.replace("theta = 26.0", "theta = 100.0"))
    proc = subprocess.run([sys.executable, "-m", "harness.cli", "scenarios", "--dir", str(tmp_path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "case.toml" in proc.stderr and "theta" in proc.stderr and "0 < theta < 90" in proc.stderr
