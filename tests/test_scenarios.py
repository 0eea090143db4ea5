"""Scenario files: the paper's cases, strict validation, the CLI listing, the EKTModel mapping."""

from __future__ import annotations

import json
import math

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


#: Scenario.digest() of the 27 cases as they were defined by one TOML file each, before the
#: scenario matrix. Checkpoints of running DEM campaigns are fingerprinted with these digests, so
#: the matrix must expand to exactly the same scenarios (a changed digest restarts a long run).
PRE_MATRIX_DIGESTS = {
    "en0.5-th24": "ef1988c79407945f27ac0f4fba95decbce0da3a7e9ee53b2eb1e698f8edbfece",
    "en0.5-th24-walls": "615c3aeacc2788f545160937d8de92186f0958469aedc45523e1760042ed5492",
    "en0.5-th24-walls10x22": "f124251d0f75a84ad184f7d5c811dc85c52e3fac54781984d16e948133b3a1be",
    "en0.5-th26": "928c1b5c42698a59788da3215d959cff8f0ba31b62928727ad83b00002ebedad",
    "en0.5-th26-walls": "b586b7fb381030750da2efcc5e6552c867f633c3495aec699d965342c71fc3af",
    "en0.5-th26-walls10x22": "1fac5ea6ff01411b91653e274f6f2b86d6a0238384426a337053ff3a97fb6a30",
    "en0.5-th28": "989fdd82ebcb87fa5e25a7d3af6e8ea50d8f83dbf88237eac55cc27e1a4460cc",
    "en0.5-th28-walls": "922ee68b26f6917ac852ce208debc31978e01df57e30a5b08f303ee832a3be65",
    "en0.5-th28-walls10x22": "f64d47e428349ab66f2c6aba9d5f4607022439a6ddbd0214411d8f0a7c48ea17",
    "en0.6-th24": "6919979aa891389e1285eb6fc6a06e1434be2ae7e76df6c09f8f3c299b5ef216",
    "en0.6-th24-walls": "65c3837d984927577cb197081b9e29a8e09bc47f36699c772d914fce331a6af3",
    "en0.6-th24-walls10x22": "dd1bdb814c1e8b8e9587f70070c25c282fc3c1a3d339520a3bb9fd8aa46054bd",
    "en0.6-th26": "7941b0f08c35e9b67e79150ec0936e42a8cd80bc23f0b0021c33f0b557cbd178",
    "en0.6-th26-walls": "1b20e3355e4ae11d2b93172242a582fc9747321a85932099ac0027f0aeadc131",
    "en0.6-th26-walls10x22": "5cafb3f5cd3a786c7505d65de64eff5aa08a56507b66a39cb740cb2f3127c19e",
    "en0.6-th28": "d295e38978c61a0aed1e9903eb8bb68c2feccbfcbcea08db05c2e784f875086f",
    "en0.6-th28-walls": "526ab2552327236986d5c9ca277e139d5540dd3f4676a9d5d8b833648585d88d",
    "en0.6-th28-walls10x22": "07ad80cf6f498a054245f5e5c826f623e0479b39dae5f9cc11f208b38008ab1b",
    "en0.7-th24": "dbe099213579212ce17b5aabb9e98ff6ed0fb065b7665e1ed647c01549fc4bea",
    "en0.7-th24-walls": "660b388378d65648f3621ad9643ebc0b7511426aa1c004a2566c43a7f54fae2c",
    "en0.7-th24-walls10x22": "a81ce9b3c39803a06e331125698e54bd932a632eb7e2c3d4f460db0deea98e8e",
    "en0.7-th26": "3269136a78079a9507912415da39f0432844b143fd107be81d8bb5dc4c81bbd6",
    "en0.7-th26-walls": "6041345f8ed22a1bc35e2ddd67e120df3720ec4319b82847cced3488606b5a3d",
    "en0.7-th26-walls10x22": "e2f3a48379a7ebb0821489a5187a9166d0557c03a1dd2379483e19bc006ab178",
    "en0.7-th28": "ccc08f0f941659f8b33f55af68020144a685244c03d2a07d449817494b41945a",
    "en0.7-th28-walls": "864bc67fe25a137427a6d8c4d1f63cdec641b92f4d25b3ecf8a02ba181e20d3a",
    "en0.7-th28-walls10x22": "1dd144f3f7fcb65296ab44068dfceaaeb7d18fe357982e33398585f696ff280a",
}


MATRIX = """
[matrix]
id = "en{en}-th{theta:g}{suffix}"
en = [0.5, 0.7]
theta = [26.0]
[base]
mu = 0.45
[base.geometry]
lx = 20.0
ly = 10.0
lz = 120.0
n_flowing = 3500
n_base = 180
[[family]]
suffix = ""
description = "e_n = {en}"
[[family]]
suffix = "-walls"
[family.sidewalls]
mu_wall = 0.3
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


@pytest.mark.parametrize("seg, ok", [(2.0, True), (10.0, True), (1.0, False), (3.0, False)])
def test_a_segment_is_a_whole_number_of_snapshot_intervals(seg, ok):
    """The engine scripts count snapshots within a segment (paper: one every 2 (d/g)^1/2): a shorter
    segment would write none, one of 3 would write one per segment, 3 apart instead of 2."""
    paper = fid_mod.get("paper")
    if ok:
        assert paper.with_(segment_t=seg).segment_t == seg
    else:
        with pytest.raises(ValueError, match="segment_t must be a whole multiple of snapshot_dt"):
            paper.with_(segment_t=seg)


def test_cli_lists_scenarios_as_json(capsys):
    from harness.cli import main

    assert main(["scenarios", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    ids = {r["id"] for r in rows}
    assert PAPER_IDS <= ids
    for r in rows:
        assert {"id", "en", "theta", "sidewalls", "n_flowing"} <= set(r)
    walls = next(r for r in rows if r["id"] == "en0.6-th28-walls")
    assert walls["sidewalls"] is True and walls["n_flowing"] == 27500


def test_cli_reports_invalid_file(tmp_path, capsys):
    from harness.cli import main

    write(tmp_path, GOOD.replace("theta = 26.0", "theta = 100.0"))
    assert main(["scenarios", "--dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "case.toml" in err and "theta" in err and "0 < theta < 90" in err


# ---------------------------------------------------------------- the scenario matrix
def test_matrix_expands_to_the_same_scenarios_as_the_single_files():
    scs = {s.id: s for s in sc_mod.load_all()}
    assert set(scs) == set(PRE_MATRIX_DIGESTS)
    # the nine no-sidewall scenes moved to the paper's base (130 glued spheres, not 180); their
    # earlier definitions are the -base180 variant family, the same physics under a new id
    moved = {k for k, s in scs.items() if not s.sidewalls}
    assert len(moved) == 9 and all(scs[k].n_base == 130 for k in moved)
    changed = [k for k, d in PRE_MATRIX_DIGESTS.items()
               if (scs[k].with_(n_base=180) if k in moved else scs[k]).digest() != d]
    assert not changed
    kept = [k for k in moved if sc_mod.get(f"{k}-base180").with_(id=k).digest() == PRE_MATRIX_DIGESTS[k]]
    assert sorted(kept) == sorted(moved)
    assert scs["en0.6-th28-walls"].description.startswith("e_n = 0.6, theta = 28 deg, sidewalls: 27500")
    assert scs["en0.5-th26"].source.endswith("paper_matrix.toml#en0.5-th26")
    assert sc_mod.get("en0.7-th24-walls10x22") == scs["en0.7-th24-walls10x22"]


def test_matrix_file_expands_and_mixes_with_single_files(tmp_path):
    write(tmp_path, MATRIX, "m")
    write(tmp_path, GOOD, "extra")
    scs = {s.id: s for s in sc_mod.load_all(tmp_path)}
    assert set(scs) == {"en0.5-th26", "en0.5-th26-walls", "en0.7-th26", "en0.7-th26-walls", "extra"}
    assert scs["en0.7-th26"].description == "e_n = 0.7" and not scs["en0.7-th26"].sidewalls
    w = scs["en0.5-th26-walls"]
    assert w.sidewalls and w.mu_wall == 0.3 and w.lx == 20.0 and w.n_base == 180
    with pytest.raises(ValueError, match="matrix file"):
        sc_mod.load(tmp_path / "m.toml")


@pytest.mark.parametrize(
    "edit, needles",
    [
        (("theta = [26.0]", "theta = [26.0, 95.0]"), ["en0.5-th95", "0 < theta < 90"]),  # each point validated
        (("n_base = 180", "n_base = 180\nbumpiness = 1"), ["'geometry.bumpiness'", "allowed keys"]),
        (("en = [0.5, 0.7]", "en = 0.5"), ["matrix.en must be a non-empty list"]),
        (("en = [0.5, 0.7]", "en = [0.5, 0.7]\ncolour = ['red']"), ["'matrix.colour'"]),
        (('suffix = "-walls"', 'suffix = ""'), ["expands to the id 'en0.5-th26' twice"]),
        (('id = "en{en}-th{theta:g}{suffix}"', 'id = "en{e}"'), ["bad id/description template"]),
    ],
)
def test_matrix_errors_name_the_file_and_field(tmp_path, edit, needles):
    p = write(tmp_path, MATRIX.replace(*edit), "m")
    with pytest.raises(ValueError) as exc:
        sc_mod.load_all(tmp_path)
    assert str(p) in str(exc.value)
    for n in needles:
        assert n in str(exc.value)


def test_an_id_defined_twice_in_a_directory_is_an_error(tmp_path):
    write(tmp_path, MATRIX, "m")
    write(tmp_path, GOOD.replace("n_base = 180", "n_base = 100"), "en0.5-th26")
    with pytest.raises(ValueError, match="also defined in"):
        sc_mod.load_all(tmp_path)
