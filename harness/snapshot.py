"""The DEM snapshot format read by the coarse-graining (``harness cg``) and written by the DEM runs.

One snapshot is one ``.npz`` file (plain ``numpy.savez``; numpy >= 1.24, no pickled objects).
Units d = rho_p = g = 1 (lengths in d, velocities in (g d)^1/2, masses in rho_p d^3, forces in
rho_p g d^3, time in (d/g)^1/2). Arrays are float64 unless stated; integer and float32 inputs
are accepted and converted.

Required keys
-------------
==============  ========  ============================================================================
key             shape     meaning
==============  ========  ============================================================================
``time``        ()        simulation time of the snapshot
``box``         (3,)      domain extent L_x, L_y, L_z > 0; the domain is [0, L_a] along each axis.
                          Along a non-periodic axis these are the physical bounds (e.g. sidewalls at
                          y = 0 and y = L_y).
``periodic``    (3,) bool whether the *flow* is periodic along x, y, z. A chute has (True, True,
                          False) even if the DEM cell is periodic in z too (YADE): say False for z.
``pos``         (N, 3)    particle centres (need not be wrapped into the box along periodic axes)
``vel``         (N, 3)    translational velocities
``omega``       (N, 3)    angular velocities (stored, not used by the coarse-graining)
``radius``      (N,)      radii > 0
``mass``        (N,)      masses > 0 (>= 0 allowed for fixed particles)
``fixed``       (N,) bool True for particles glued to the base (boundary particles, eq. 14)
==============  ========  ============================================================================

Contact keys (all five present, or all five absent: then the snapshot has no contacts and
contact stresses are unavailable; K = 0 arrays are allowed and mean "no contacts")
---------------------------------------------------------------------------------------------------
==================  ======  ======================================================================
key                 shape   meaning
==================  ======  ======================================================================
``id1``, ``id2``    (K,)    integer particle indices into the arrays above, id1 != id2.
                            ``id2 = -1`` means a boundary body that is not a particle (a flat wall
                            or floor box); then id1 must be a particle.
``force``           (K, 3)  total contact force (normal + tangential, springs and dashpots) ON id1
                            FROM id2.
``contact_point``   (K, 3)  contact point, in the periodic frame of id1 (next to pos[id1]).
``shift``           (K, 3)  Cartesian offset in length units added to pos[id2] to get the periodic
                            image of id2 that touches id1 (zeros when no boundary is crossed;
                            in YADE: ``O.cell.hSize * i.cellDist`` when the positions are
                            *unwrapped*, or computed after wrapping). Ignored when id2 = -1.
==================  ======  ======================================================================

Wall contacts may instead be given as three extra keys (the spelling of ``yade_scripts``):
``wall_id1`` (Kw,) the sphere, ``wall_force`` (Kw, 3) the force ON the sphere FROM the wall,
``wall_point`` (Kw, 3) the contact point in the sphere's frame; they are merged as id2 = -1 rows.

Optional keys: ``meta`` (a JSON object as a string: run parameters, provenance) and ``gravity``
(3,) the gravitational acceleration vector (e.g. (sin θ, 0, -cos θ) for a chute).

Writing from YADE (system python, numpy 1.24), consistent with the above
---------------------------------------------------------------------
* ``pos`` = ``b.state.pos`` as YADE stores it (not wrapped), ``shift`` = ``O.cell.hSize *
  i.cellDist`` and ``contact_point`` = ``i.geom.contactPoint``: these three are mutually
  consistent and the CG needs no wrapping along periodic axes. (If you store wrapped positions
  p1, p2, use ``shift = p1 - p2 + (b2.pos + hSize cellDist - b1.pos)`` and move
  ``contact_point`` by ``p1 - b1.pos``.)
* ``force`` = ``-(i.phys.normalForce + i.phys.shearForce + tangential dashpot)``: YADE stores the
  force on id2, and its ``shearForce`` is the elastic part only; the tangential dashpot force
  (which the ViscEl law applies only while the contact sticks, and does not store) must be added
  from the relative velocity at the contact point, as ``yade_scripts`` does. ``force`` must be the
  force the particles felt: the contact stress and the dissipation rate of the coarse-graining
  (:mod:`harness.cg.fields`) both rest on it.
* A contact with a non-sphere body (the floor box, a sidewall): id1 = the sphere, id2 = -1, force
  on the sphere, contact point from ``i.geom``. If YADE has the box as id1, swap and negate.
* ``fixed`` = ``not b.dynamic``; ``gravity`` = NewtonIntegrator.gravity; ``periodic`` = (True,
  True, False) for the periodic chute, (True, False, False) with sidewalls.

Validation (``load_snapshot``) raises ``ValueError`` naming the file and the field for: a missing
required key, a wrong shape, non-finite values, radius/mass/box <= 0, contact ids out of range,
id1 == id2, and a contact whose branch is longer than 1.1 times the sum of radii (which is what a
wrong ``shift`` convention produces).
"""

from __future__ import annotations

import io
import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from continuum.fileio import atomic_write_bytes

PARTICLE_KEYS = ("pos", "vel", "omega", "radius", "mass", "fixed")
CONTACT_KEYS = ("id1", "id2", "force", "contact_point", "shift")
REQUIRED_KEYS = ("time", "box", "periodic") + PARTICLE_KEYS
OPTIONAL_KEYS = ("meta", "gravity")
#: alternative spelling of wall contacts (as written by yade_scripts): merged as id2 = -1 rows
WALL_KEYS = ("wall_id1", "wall_force", "wall_point")
WALL_ID = -1
#: branch longer than this times (r1 + r2) (or r1 for walls) is rejected as an inconsistent contact
BRANCH_TOLERANCE = 1.1


#: Measurements within this distance (d) of a flat sidewall are left out (the paper's Sec. 2.2: the
#: coarse-graining kernel would reach beyond the wall there); used by the coarse-graining and by the
#: DEM stopping rule's slab profiles alike.
WALL_BAND = 2.0


@dataclass(frozen=True)
class Snapshot:
    """One validated DEM snapshot (see the module docstring for the meaning of each field)."""

    time: float
    box: np.ndarray
    periodic: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    omega: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    fixed: np.ndarray
    id1: np.ndarray
    id2: np.ndarray
    force: np.ndarray
    contact_point: np.ndarray
    shift: np.ndarray
    has_contacts: bool = True
    gravity: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    source: str = "<arrays>"

    @property
    def n_particles(self) -> int:
        return int(self.pos.shape[0])

    @property
    def n_contacts(self) -> int:
        return int(self.id1.shape[0])

    @property
    def n_flowing(self) -> int:
        return int(np.count_nonzero(~self.fixed))


def interior_y(snap: Snapshot, band: float = WALL_BAND) -> tuple[float, float]:
    """The spanwise range [band, L_y - band] of a snapshot between sidewalls (y not periodic)."""
    Ly = float(snap.box[1])
    if Ly - band <= band:
        raise ValueError(f"{snap.source}: wall_band {band:g} leaves nothing of L_y = {Ly:g}")
    return band, Ly - band


def _fail(source: str, key: str, msg: str) -> ValueError:
    return ValueError(f"{source}: field '{key}': {msg}")


def _float_array(arrays: dict, key: str, shape: tuple, source: str) -> np.ndarray:
    try:
        a = np.asarray(arrays[key])
    except KeyError:
        raise ValueError(f"{source}: missing required field '{key}'") from None
    if a.dtype == object or not (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
        raise _fail(source, key, f"must be numeric, got dtype {a.dtype}")
    a = a.astype(np.float64)
    if a.shape != shape:
        raise _fail(source, key, f"expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise _fail(source, key, f"non-finite value at index {tuple(int(b) for b in bad)}")
    return a


def _bool_array(arrays: dict, key: str, shape: tuple, source: str) -> np.ndarray:
    try:
        a = np.asarray(arrays[key])
    except KeyError:
        raise ValueError(f"{source}: missing required field '{key}'") from None
    if a.shape != shape:
        raise _fail(source, key, f"expected shape {shape}, got {a.shape}")
    if a.dtype != bool:
        if not np.issubdtype(a.dtype, np.integer) or not np.all((a == 0) | (a == 1)):
            raise _fail(source, key, f"must be boolean (or 0/1 integers), got dtype {a.dtype}")
    return a.astype(bool)


def _int_array(arrays: dict, key: str, shape: tuple, source: str) -> np.ndarray:
    a = np.asarray(arrays[key])
    if a.shape != shape:
        raise _fail(source, key, f"expected shape {shape}, got {a.shape}")
    if a.size and not np.issubdtype(a.dtype, np.integer):
        if not np.issubdtype(a.dtype, np.floating) or not np.all(np.isfinite(a)) or np.any(a != np.round(a)):
            raise _fail(source, key, f"must be integer particle indices, got dtype {a.dtype}")
    return a.astype(np.int64)


def validate_arrays(arrays: dict[str, Any], source: str = "<arrays>") -> Snapshot:
    """Check a mapping of snapshot arrays against the format and return a :class:`Snapshot`."""
    missing = [k for k in REQUIRED_KEYS if k not in arrays]
    if missing:
        raise ValueError(f"{source}: missing required field(s) {missing}")
    time = _float_array(arrays, "time", (), source)
    box = _float_array(arrays, "box", (3,), source)
    if np.any(box <= 0):
        raise _fail(source, "box", f"all extents must be > 0, got {box.tolist()}")
    periodic = _bool_array(arrays, "periodic", (3,), source)
    pos = np.asarray(arrays["pos"])
    if pos.ndim != 2 or pos.shape[1:] != (3,):
        raise _fail(source, "pos", f"expected shape (N, 3), got {pos.shape}")
    n = pos.shape[0]
    if n == 0:
        raise _fail(source, "pos", "no particles (N = 0)")
    pos = _float_array(arrays, "pos", (n, 3), source)
    vel = _float_array(arrays, "vel", (n, 3), source)
    omega = _float_array(arrays, "omega", (n, 3), source)
    radius = _float_array(arrays, "radius", (n,), source)
    mass = _float_array(arrays, "mass", (n,), source)
    fixed = _bool_array(arrays, "fixed", (n,), source)
    if np.any(radius <= 0):
        i = int(np.argmax(radius <= 0))
        raise _fail(source, "radius", f"must be > 0, got {radius[i]} at index {i}")
    # fixed particles carry no mass into the CG: 0 is allowed for them (YADE may store 0)
    bad = (mass <= 0) & ~fixed | (mass < 0)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise _fail(source, "mass", f"must be > 0 for flowing particles (>= 0 for fixed), got {mass[i]} at index {i}")

    present = [k for k in CONTACT_KEYS if k in arrays]
    if present and len(present) != len(CONTACT_KEYS):
        raise ValueError(f"{source}: contact fields must be all present or all absent; "
                         f"missing {[k for k in CONTACT_KEYS if k not in arrays]}")
    has_contacts = bool(present)
    if has_contacts:
        id1 = np.asarray(arrays["id1"])
        if id1.ndim != 1:
            raise _fail(source, "id1", f"expected shape (K,), got {id1.shape}")
        k = id1.shape[0]
        id1 = _int_array(arrays, "id1", (k,), source)
        id2 = _int_array(arrays, "id2", (k,), source)
        force = _float_array(arrays, "force", (k, 3), source)
        cpoint = _float_array(arrays, "contact_point", (k, 3), source)
        shift = _float_array(arrays, "shift", (k, 3), source)
        if k:
            if id1.min() < 0 or id1.max() >= n:
                raise _fail(source, "id1", f"indices must be in [0, {n - 1}], got range [{id1.min()}, {id1.max()}]")
            if id2.min() < WALL_ID or id2.max() >= n:
                raise _fail(source, "id2", f"indices must be in [-1 (wall), {n - 1}], "
                            f"got range [{id2.min()}, {id2.max()}]")
            if np.any(id1 == id2):
                raise _fail(source, "id2", f"contact {int(np.argmax(id1 == id2))} has id1 == id2")
            _check_branches(source, pos, radius, id1, id2, cpoint, shift)
    else:
        id1 = id2 = np.zeros(0, np.int64)
        force = cpoint = shift = np.zeros((0, 3))
    wall_present = [k for k in WALL_KEYS if k in arrays]
    if wall_present:
        if len(wall_present) != len(WALL_KEYS) or not has_contacts:
            raise ValueError(f"{source}: wall contact fields {list(WALL_KEYS)} must come all together "
                             "and with the contact fields")
        wid = np.asarray(arrays["wall_id1"])
        if wid.ndim != 1:
            raise _fail(source, "wall_id1", f"expected shape (Kw,), got {wid.shape}")
        kw = wid.shape[0]
        wid = _int_array(arrays, "wall_id1", (kw,), source)
        wforce = _float_array(arrays, "wall_force", (kw, 3), source)
        wpoint = _float_array(arrays, "wall_point", (kw, 3), source)
        if kw:
            if wid.min() < 0 or wid.max() >= n:
                raise _fail(source, "wall_id1", f"indices must be in [0, {n - 1}], "
                            f"got range [{wid.min()}, {wid.max()}]")
            _check_branches(source, pos, radius, wid, np.full(kw, WALL_ID), wpoint, np.zeros((kw, 3)), "wall_point")
            id1, id2 = np.concatenate([id1, wid]), np.concatenate([id2, np.full(kw, WALL_ID)])
            force, cpoint = np.vstack([force, wforce]), np.vstack([cpoint, wpoint])
            shift = np.vstack([shift, np.zeros((kw, 3))])

    gravity = _float_array(arrays, "gravity", (3,), source) if "gravity" in arrays else None
    meta: dict = {}
    if "meta" in arrays:
        raw = np.asarray(arrays["meta"])
        try:
            meta = json.loads(str(raw[()]))
        except (json.JSONDecodeError, TypeError) as exc:
            raise _fail(source, "meta", f"must be a JSON object string ({exc})") from None
        if not isinstance(meta, dict):
            raise _fail(source, "meta", "must be a JSON object string")
    return Snapshot(float(time), box, periodic, pos, vel, omega, radius, mass, fixed, id1, id2, force,
                    cpoint, shift, has_contacts, gravity, meta, source)


def _check_branches(source, pos, radius, id1, id2, cpoint, shift, point_key="contact_point") -> None:
    """Reject contacts whose geometry cannot be a touching pair: this is how a wrong ``shift``
    convention (box units instead of lengths, sign, image of id1 instead of id2) shows up."""
    wall = id2 == WALL_ID
    j = np.where(wall, 0, id2)
    r2 = np.where(wall, 0.0, radius[j])
    far = np.where(wall[:, None], cpoint, pos[j] + shift)
    dist = np.linalg.norm(pos[id1] - far, axis=1)
    bad = dist > BRANCH_TOLERANCE * (radius[id1] + r2)
    if np.any(bad):
        c = int(np.argmax(bad))
        if wall[c]:
            raise _fail(source, point_key, f"wall contact {c} (id1={id1[c]}): the contact point is {dist[c]:.4g} "
                        f"from pos[id1], more than {BRANCH_TOLERANCE} x its radius")
        raise _fail(source, "shift",
                    f"contact {c} (id1={id1[c]}, id2={id2[c]}): distance from pos[id1] to pos[id2] + shift is "
                    f"{dist[c]:.4g} > {BRANCH_TOLERANCE} x sum of radii; shift must be the Cartesian "
                    "offset added to pos[id2] to reach the image touching id1")
    dc = np.linalg.norm(cpoint - pos[id1], axis=1)
    bad = dc > BRANCH_TOLERANCE * radius[id1]
    if np.any(bad):
        c = int(np.argmax(bad))
        raise _fail(source, point_key, f"contact {c}: contact point is {dc[c]:.4g} from pos[id1], "
                    f"more than {BRANCH_TOLERANCE} x radius[id1]; it must be given in the frame of id1")


def load_snapshot(path: str | os.PathLike) -> Snapshot:
    """Read and validate one snapshot ``.npz`` (format in the module docstring)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"snapshot not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        # truncated, empty or bit-flipped files fail in np.load or while a member is read
        raise ValueError(f"{path}: not a readable .npz snapshot ({type(exc).__name__}: {exc})") from None
    return validate_arrays(arrays, str(path))


def write_snapshot(path: str | os.PathLike, **arrays: Any) -> Path:
    """Validate ``arrays`` (keys of the module docstring; ``meta`` may be a dict) and write them
    atomically to ``path`` (temporary file + rename, so a reader never sees a partial file)."""
    path = Path(path)
    arrays = dict(arrays)
    if isinstance(arrays.get("meta"), dict):
        arrays["meta"] = json.dumps(arrays["meta"])
    unknown = set(arrays) - set(REQUIRED_KEYS) - set(CONTACT_KEYS) - set(OPTIONAL_KEYS) - set(WALL_KEYS)
    if unknown:
        raise ValueError(f"{path}: unknown snapshot field(s) {sorted(unknown)}")
    validate_arrays(arrays, str(path))
    out = {k: np.asarray(v) for k, v in arrays.items()}
    buf = io.BytesIO()
    np.savez(buf, **out)
    atomic_write_bytes(path, buf.getvalue())
    return path


def snapshot_arrays(s: Snapshot) -> dict[str, Any]:
    """The arrays of a :class:`Snapshot` as keyword arguments for :func:`write_snapshot`."""
    out = {k: getattr(s, k) for k in REQUIRED_KEYS}
    if s.has_contacts:
        out.update({k: getattr(s, k) for k in CONTACT_KEYS})
    if s.gravity is not None:
        out["gravity"] = s.gravity
    if s.meta:
        out["meta"] = s.meta
    return out
