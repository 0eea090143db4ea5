"""The snapshot format (harness.snapshot): round trip, atomic writes, validation messages."""

import json
import os

import numpy as np
import pytest

from harness.snapshot import load_snapshot, snapshot_arrays, validate_arrays, write_snapshot


def arrays(n=4, k=2, **over):
    rng = np.random.default_rng(0)
    pos = np.column_stack([np.arange(n) * 1.0, np.zeros(n), np.full(n, 1.5)])
    a = dict(time=3.25, box=np.array([10.0, 5.0, 20.0]), periodic=np.array([True, True, False]), pos=pos,
             vel=rng.normal(size=(n, 3)), omega=rng.normal(size=(n, 3)), radius=np.full(n, 0.5),
             mass=np.full(n, np.pi / 6), fixed=np.array([True] + [False] * (n - 1)),
             id1=np.arange(1, k + 1), id2=np.arange(0, k), force=rng.normal(size=(k, 3)),
             contact_point=pos[1:k + 1] - [0.5, 0, 0], shift=np.zeros((k, 3)))
    a.update(over)
    return a


def test_round_trip_with_meta_and_gravity(tmp_path):
    a = arrays(gravity=np.array([0.44, 0.0, -0.9]), meta={"en": 0.7, "theta": 26})
    p = write_snapshot(tmp_path / "sub" / "s.npz", **a)
    s = load_snapshot(p)
    assert s.time == 3.25 and s.n_particles == 4 and s.n_contacts == 2 and s.n_flowing == 3
    assert s.has_contacts and s.meta == {"en": 0.7, "theta": 26}
    for k in ("pos", "vel", "omega", "radius", "mass", "force", "contact_point", "shift", "gravity"):
        assert np.array_equal(getattr(s, k), a[k]), k
    assert s.fixed.dtype == bool and s.id1.dtype == np.int64
    # snapshot_arrays is the inverse of loading
    p2 = write_snapshot(tmp_path / "t.npz", **snapshot_arrays(s))
    assert np.array_equal(load_snapshot(p2).pos, s.pos)
    assert [f for f in os.listdir(tmp_path / "sub")] == ["s.npz"]  # no temporary left behind


def test_plain_numpy_savez_as_written_by_yade_python(tmp_path):
    """What the DEM runs do: numpy.savez with the documented keys, ints for ids, 0/1 for fixed,
    float32 velocities, meta as a JSON string; K = 0 contacts allowed."""
    a = arrays(k=0, fixed=np.array([1, 0, 0, 0], dtype=np.int8), vel=np.zeros((4, 3), np.float32),
               meta=json.dumps({"seed": 1}))
    a["id1"] = a["id2"] = np.zeros(0, np.int32)
    np.savez(tmp_path / "y.npz", **a)
    s = load_snapshot(tmp_path / "y.npz")
    assert s.has_contacts and s.n_contacts == 0 and s.fixed.tolist() == [True, False, False, False]
    assert s.vel.dtype == np.float64 and s.meta == {"seed": 1}


def test_wall_keys_of_the_yade_scripts_are_merged(tmp_path):
    a = arrays(wall_id1=np.array([3]), wall_force=np.array([[0.0, 0.0, 2.0]]),
               wall_point=np.array([[3.0, 0.0, 1.0]]))
    np.savez(tmp_path / "w.npz", **a)
    s = load_snapshot(tmp_path / "w.npz")
    assert s.n_contacts == 3 and s.id1.tolist() == [1, 2, 3] and s.id2.tolist() == [0, 1, -1]
    assert np.array_equal(s.force[2], [0.0, 0.0, 2.0]) and np.array_equal(s.shift[2], [0, 0, 0])
    with pytest.raises(ValueError, match="wall_point"):
        validate_arrays(arrays(wall_id1=np.array([3]), wall_force=np.array([[0.0, 0, 2]]),
                               wall_point=np.array([[3.0, 0.0, 5.0]])))  # 3.5 d from the sphere centre
    with pytest.raises(ValueError, match="all together"):
        validate_arrays(arrays(wall_id1=np.array([3])))


def test_fixed_particles_may_have_zero_mass():
    s = validate_arrays(arrays(mass=np.array([0.0, 1.0, 1.0, 1.0])))  # index 0 is fixed
    assert s.mass[0] == 0.0
    with pytest.raises(ValueError, match="mass"):
        validate_arrays(arrays(mass=np.array([1.0, 0.0, 1.0, 1.0])))  # a flowing one


def test_particles_only_snapshot(tmp_path):
    a = {k: v for k, v in arrays().items() if k not in ("id1", "id2", "force", "contact_point", "shift")}
    np.savez(tmp_path / "p.npz", **a)
    s = load_snapshot(tmp_path / "p.npz")
    assert not s.has_contacts and s.n_contacts == 0


@pytest.mark.parametrize("change,field", [
    (dict(pos=np.array([[0, 0, np.nan]] * 4)), "pos"),
    (dict(vel=np.zeros((3, 3))), "vel"),
    (dict(radius=np.array([0.5, 0.5, 0.0, 0.5])), "radius"),
    (dict(mass=np.array([1.0, -1.0, 1.0, 1.0])), "mass"),
    (dict(box=np.array([10.0, 0.0, 1.0])), "box"),
    (dict(periodic=np.array([True, False])), "periodic"),
    (dict(fixed=np.array([0.5, 0, 0, 0])), "fixed"),
    (dict(id2=np.array([0, 9])), "id2"),
    (dict(id1=np.array([1, 1]), id2=np.array([0, 1])), "id2"),
    (dict(force=np.array([[1.0, 0, 0], [np.inf, 0, 0]])), "force"),
    (dict(id1=np.array([1.5, 2.0])), "id1"),
    # wrong shift convention (a whole box length on a pair that does not cross the boundary, as a
    # sign error or the image of id1 instead of id2 produces) puts the image far away
    (dict(shift=np.array([[0.0, 0, 0], [10.0, 0, 0]])), "shift"),
    (dict(contact_point=np.array([[5.0, 0, 1.5], [1.5, 0, 1.5]])), "contact_point"),
    (dict(meta="not json"), "meta"),
])
def test_validation_errors_name_file_and_field(tmp_path, change, field):
    np.savez(tmp_path / "bad.npz", **arrays(**change))
    with pytest.raises(ValueError, match=rf"bad\.npz.*'{field}'"):
        load_snapshot(tmp_path / "bad.npz")


def test_missing_and_partial_keys(tmp_path):
    a = arrays()
    del a["mass"]
    np.savez(tmp_path / "m.npz", **a)
    with pytest.raises(ValueError, match="mass"):
        load_snapshot(tmp_path / "m.npz")
    a = arrays()
    del a["shift"]
    with pytest.raises(ValueError, match="all present or all absent"):
        validate_arrays(a)
    with pytest.raises(FileNotFoundError):
        load_snapshot(tmp_path / "none.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="junk.npz"):
        load_snapshot(tmp_path / "junk.npz")


def test_write_rejects_unknown_and_invalid(tmp_path):
    with pytest.raises(ValueError, match="unknown"):
        write_snapshot(tmp_path / "u.npz", **arrays(colour=np.zeros(4)))
    with pytest.raises(ValueError, match="pos"):
        write_snapshot(tmp_path / "v.npz", **arrays(pos=np.full((4, 3), np.nan)))
    assert not list(tmp_path.iterdir())  # nothing written on failure


def test_wall_contact_id2_minus_one():
    a = arrays(k=1, id1=np.array([2]), id2=np.array([-1]), contact_point=np.array([[2.0, 0.0, 1.0]]))
    s = validate_arrays(a)
    assert s.id2.tolist() == [-1]
    with pytest.raises(ValueError, match="id1"):
        validate_arrays(arrays(k=1, id1=np.array([-1]), id2=np.array([2]),
                               contact_point=np.array([[2.0, 0, 1.0]])))


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 30), k=st.integers(0, 10), seed=st.integers(0, 2**16), t=st.floats(-1e6, 1e6))
def test_round_trip_property(tmp_path_factory, n, k, seed, t):
    """Any valid snapshot survives write/load bit for bit (float64 arrays, bool flags, int ids)."""
    rng = np.random.default_rng(seed)
    box = rng.uniform(1.0, 50.0, 3)
    pos = rng.uniform(0, 1, (n, 3)) * box
    radius = rng.uniform(0.1, 1.0, n)
    i1 = rng.integers(0, n, k) if n > 1 else np.zeros(0, int)
    k = i1.size
    i2 = np.where(rng.uniform(size=k) < 0.2, -1, (i1 + 1) % n) if n > 1 else np.zeros(0, int)
    # place the partner's image at contact distance, the contact point on the segment
    d = rng.normal(size=(k, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True) + 1e-300
    r2 = np.where(i2 >= 0, radius[np.maximum(i2, 0)], 0.0)
    far = pos[i1] - d * (radius[i1] + r2)[:, None]
    shift = np.where((i2 >= 0)[:, None], far - pos[np.maximum(i2, 0)], 0.0)
    cp = pos[i1] - d * radius[i1][:, None]
    a = dict(time=t, box=box, periodic=rng.uniform(size=3) < 0.5, pos=pos, vel=rng.normal(size=(n, 3)),
             omega=rng.normal(size=(n, 3)), radius=radius, mass=rng.uniform(0.1, 2, n),
             fixed=rng.uniform(size=n) < 0.3, id1=i1, id2=i2, force=rng.normal(size=(k, 3)),
             contact_point=cp, shift=shift)
    p = write_snapshot(tmp_path_factory.mktemp("rt") / "s.npz", **a)
    s = load_snapshot(p)
    for key, v in a.items():
        got = getattr(s, key)
        assert np.array_equal(got, v), key
