"""Generate one self-contained YADE script for a scenario at a fidelity, from per-effect blocks.

The template ``chute.py.in`` holds the parts every chute needs; this module writes the parameter
block at the top and inserts only the blocks the scene's effects call for
(`harness.scenarios.Scenario.effects`), so each script is that scene's driver and nothing else:

- ``sidewalls``: the wall parameters and material (friction μ_wall), the two flat walls (tiled boxes),
  the escape check through the walls and the confined y direction (base layout, lattice,
  snapshot frame); without it the y direction is periodic and the script holds no wall code.
- ``friction`` (μ > 0): tangential springs and dashpots (k_t = 2/7 k_n, γ_t = 2/7 γ_n) and free
  rotations; without it the material has no tangential terms and rotations are blocked.
- ``stresses``: the contact loop that writes forces (with the tangential dashpot part YADE does
  not store) into the snapshots; without it snapshots hold particles only.

Units d = ρ_p = g = 1. The script runs as ``yade -n -j1 -x script.py CONTROL.json`` under the
system python; it needs numpy only.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any

from harness import base_layer

TEMPLATE = Path(__file__).with_name("chute.py.in")

#: Sidewall thickness (d) and the gap between wall and cell boundary in y.
WALL_T = 1.0
#: Walls reach 0.45 of the cell height, far above the free surface (a sphere over them counts as
#: escaped); they are built from tiles (`tiled_box` in the template), as is the floor.
WALL_HEIGHT_FRACTION = 0.45

#: The collider's Verlet distance (YADE's ``verletDist``; negative = times the smallest radius):
#: bounds enlarged by 0.05 d instead of YADE's default 0.25 d (-0.5). The collider re-sorts when
#: a body leaves its enlarged bound, so this sets how many candidate pairs the InteractionLoop
#: checks, not which spheres touch (the same end state to round-off). Measured on the flowing
#: 3680-sphere scene, alternating candidates: 1.3x faster at the standard level (k_n = 2e4), the
#: same speed at the paper level (k_n = 2e5: smaller steps, fewer collider passes) —
#: benchmarks/bench_yade_verlet.py, benchmarks/results/yade_verlet{_standard,}.json.
VERLET_DIST = -0.1

#: The y direction, per effect: placeholder -> (text with sidewalls, text without).
_LATERAL = {
    "@LATTICE_Y@": ("    ny = int(math.floor((LY - 0.2) / SPACING))\n"
                    "    ylo = Y0 + 0.6  # first row 0.6 d from the y = 0 sidewall\n"
                    "    dy = (LY - 1.2) / max(ny - 1, 1)",
                    "    ny = int(math.floor(LY / SPACING))\n"
                    "    ylo = Y0 + 0.5 * LY / ny\n"
                    "    dy = LY / ny"),
    "@WRAP@": ("    return np.array([w[0], w[1] - Y0, w[2] - Z0])", "    return np.array([w[0], w[1], w[2] - Z0])"),
    "@PERIODIC_Y@": ("False", "True"),
}
_WALL_MATERIAL = '    wmat = O.materials.append(material(MU_WALL, "wall"))  # particle-wall friction 0.35'
_WALLS = """\
    # Flat frictional sidewalls: inner faces at y = 0 and y = LY (snapshot frame), over the whole
    # period in x, from the floor bottom to WALL_TOP.
    for y_wall in (Y0 - WALL_T, Y0 + LY):  # the lower face of each wall
        tiled_box((0.0, y_wall, Z0 - 1.0), (LX, y_wall + WALL_T, WALL_TOP), wmat)"""
_ESCAPE_WALLS = "    bad |= (pos[:, 1] < Y0) | (pos[:, 1] > Y0 + LY) | (z > WALL_TOP)  # through or over a sidewall"
_TANGENTIAL = "ks=2 * KT, cs=2 * GT, frictionAngle=math.atan(mu)"
_NO_TANGENTIAL = "ks=0.0, cs=0.0, frictionAngle=0.0"
_NO_TANGENTIAL_COMMENT = "    # frictionless (mu = 0): no tangential spring or dashpot"
_RESET_TANGENTIAL = "                m.ks, m.cs = 2 * KT, 2 * GT"
_BLOCK_ROTATION = '        b.state.blockedDOFs = "XYZ"  # frictionless: no torque, rotations not integrated'
_SNAPSHOT_CONTACTS = "    arrays.update(contacts())"

_CONTACT_FUNCTION_HEAD = '''
def contacts():
    """Contacts for stresses. ``force`` is the total force ON id1 FROM id2: YADE's stored
    normalForce (elastic + normal dashpot, clipped at zero) + shearForce (elastic, Coulomb-capped)
    act on body 2, so they are negated; the tangential dashpot gamma_t v_t, which YADE applies only
    when the contact does not slide and does not store, is added from the relative velocity at
    the contact point. ``contact_point`` is given in id1's wrapped frame; ``shift`` is the
    Cartesian offset added to id2's (wrapped) position to get the image touching id1.
    Contacts with the fixed boxes go to wall_id1 (the sphere), wall_force (force ON the sphere
    FROM the box) and wall_point."""
    nsph = N_BASE + N_FLOWING
    H = O.cell.hSize
    PERIOD = np.array([LX, LY_CELL, LZ])
    id1, id2, force, point, shift = [], [], [], [], []
    wid, wforce, wpoint = [], [], []
    for i in O.interactions:
        if not i.isReal:
            continue
        ph, ge = i.phys, i.geom
        s1, s2 = O.bodies[i.id1].state, O.bodies[i.id2].state
        cd = i.cellDist
        shift2 = H * Vector3(cd[0], cd[1], cd[2])
        f2 = ph.normalForce + ph.shearForce  # acts on body 2
'''
_CONTACT_DASHPOT = '''\
        fmax2 = ph.normalForce.squaredNorm() * ph.tangensOfFrictionAngle ** 2
        if ph.shearForce.squaredNorm() < fmax2 * (1.0 - 1e-10):  # sticking: YADE added gamma_t v_t
            c1x = ge.contactPoint - s1.pos
            c2x = ge.contactPoint - s2.pos - shift2
            vrel = (s1.vel + s1.angVel.cross(c1x)) - (s2.vel + s2.angVel.cross(c2x))
            vt = vrel - ge.normal.dot(vrel) * ge.normal
            f2 = f2 + ph.cs * vt
'''
_CONTACT_FUNCTION_TAIL = '''\
        f1 = -np.array(tuple(f2))
        if i.id1 < nsph and i.id2 < nsph:
            p1w = wrap(s1.pos)
            id1.append(i.id1); id2.append(i.id2); force.append(f1)
            point.append(p1w + np.array(tuple(ge.contactPoint - s1.pos)))
            sh = np.array(tuple(s2.pos + shift2 - s1.pos)) - (wrap(s2.pos) - p1w)
            shift.append(np.round(sh / PERIOD) * PERIOD)  # exact lattice vector
        else:  # one body is a fixed box
            sph, fs = (s1, f1) if i.id1 < nsph else (s2, -f1)
            cp = ge.contactPoint if i.id1 < nsph else ge.contactPoint - shift2
            wid.append(i.id1 if i.id1 < nsph else i.id2); wforce.append(fs)
            wpoint.append(wrap(sph.pos) + np.array(tuple(cp - sph.pos)))
    as3 = lambda a: np.array(a, dtype=float).reshape(-1, 3)
    return dict(id1=np.array(id1, dtype=np.int64), id2=np.array(id2, dtype=np.int64), force=as3(force),
                contact_point=as3(point), shift=as3(shift), wall_id1=np.array(wid, dtype=np.int64),
                wall_force=as3(wforce), wall_point=as3(wpoint))
'''


def parameters(scenario, fidelity_name: str, contact) -> dict[str, Any]:
    """The values written at the top of the script (names as in the script)."""
    eff = scenario.effects()
    walls = "sidewalls" in eff
    p: dict[str, Any] = {
        "SCENARIO_ID": scenario.id,
        "FIDELITY": fidelity_name,
        "EN": scenario.en,
        "THETA_DEG": scenario.theta,
        "MU": scenario.mu if "friction" in eff else 0.0,
        "LX": scenario.lx,
        "LY": scenario.ly,
        "LZ": scenario.lz,
        "N_FLOWING": scenario.n_flowing,
        "N_BASE": scenario.n_base,
        "SEED": scenario.seed,
        "KN": contact.kn,
        "GN": contact.gn,
        "DT": contact.dt,
        "MASS": 3.141592653589793 / 6.0,
        "SPACING": 1.1,
        "Z0": 1.0,
        "VERLET_DIST": VERLET_DIST,
    }
    layer = base_layer.generate(scenario)
    p["BASE_XY"] = [[float(x), float(y)] for x, y in layer.xy]
    p["BASE_RNG_STATE"] = layer.rng_state
    if "friction" in eff:
        p["KT"] = contact.kt
        p["GT"] = contact.gt
    if walls:
        p["MU_WALL"] = scenario.mu_wall
        p["WALL_T"] = WALL_T
        p["WALL_TOP"] = WALL_HEIGHT_FRACTION * scenario.lz  # cell z of the wall tops (floor bottom at 0)
        p["Y0"] = WALL_T + 1.0
        p["LY_CELL"] = scenario.ly + 2.0 * (WALL_T + 1.0)
    else:
        p["Y0"] = 0.0
        p["LY_CELL"] = scenario.ly
    return p


_COMMENTS = {
    "EN": "particle-particle normal restitution (target of the calibration)",
    "THETA_DEG": "inclination, degrees (gravity is tilted as the control file says: 0 while settling)",
    "MU": "particle-particle Coulomb friction",
    "LX": "down-slope period (d)",
    "LY": "spanwise period (d)",
    "LZ": "cell height (d); far above the free surface",
    "KN": "pair normal stiffness k_n (force/length) = kn[m g/d] * m",
    "GN": "pair normal damping gamma_n, set for YADE's tensile clipping (harness.dem.contact)",
    "KT": "pair tangential stiffness k_t = 2/7 k_n",
    "GT": "pair tangential damping gamma_t = 2/7 gamma_n",
    "DT": "time step = t_c/50 (particle-particle t_c of eq. 2)",
    "MU_WALL": "particle-sidewall Coulomb friction",
    "Z0": "floor top in cell coordinates (snapshots use z - Z0: floor at 0, base centres at 0.5)",
    "Y0": "cell y of the snapshot frame's y = 0",
    "SPACING": "lattice spacing of the initial loose packing (d)",
    "N_FLOWING": "flowing spheres (body ids N_BASE .. N_BASE + N_FLOWING - 1)",
    "N_BASE": "glued base spheres (body ids 0 .. N_BASE - 1); boxes come after the spheres",
    "SEED": "seed of the base layout, the initial lattice jitter and velocities",
    "BASE_XY": "x, y of the glued spheres (snapshot frame), generated once for both engines (harness.base_layer)",
    "BASE_RNG_STATE": "numpy PCG64 state after the base's draws: the lattice jitter and velocities continue it",
    "MASS": "particle mass pi/6 (d = rho_p = 1)",
    "WALL_T": "sidewall thickness (d)",
    "WALL_TOP": "cell z of the sidewall tops; a sphere above them counts as escaped",
    "LY_CELL": "cell size in y (= LY: periodic)",
    "VERLET_DIST": "collider bound enlargement, times the smallest radius (numerics only: yade_scripts.generate)",
}
#: Comments that differ in a scene with sidewalls.
_COMMENTS_WALLS = {
    "LY": "channel width between the sidewalls (d)",
    "Y0": "cell y of the inner face of the y = 0 sidewall (the snapshot frame's y = 0)",
    "LY_CELL": "cell size in y: the channel, the walls and a 1 d gap each side",
}


def _param_block(p: dict[str, Any], meta: dict[str, Any], walls: bool) -> str:
    comments = {**_COMMENTS, **_COMMENTS_WALLS} if walls else _COMMENTS
    lines = []
    for k, v in p.items():
        c = comments.get(k)
        lines.append(f"{k} = {v!r}" + (f"  # {c}" if c else ""))
    lines.append("SNAPSHOT_META = " + json.dumps(meta, sort_keys=True))
    return "\n".join(lines)


def generate(scenario, fidelity_name: str, contact) -> str:
    """The YADE script text for an (already fidelity-adjusted) scenario and its contact parameters."""
    eff = scenario.effects()
    p = parameters(scenario, fidelity_name, contact)
    meta = {
        "scenario": scenario.id,
        "fidelity": fidelity_name,
        "effects": eff,
        "contact": contact.to_dict(),
        "units": "d = rho_p = g = 1",
        "frame": "x down-slope, z normal to the base; floor top at z = 0"
                 + ("; walls at y = 0 and y = ly" if "sidewalls" in eff else ""),
        "force_convention": "force ON id1 FROM id2, incl. normal and tangential dashpots",
        "wall_contacts": "separate keys wall_id1, wall_force (ON the sphere), wall_point",
    }
    subs = {
        "@SCENARIO_ID@": scenario.id,
        "@FIDELITY@": fidelity_name,
        "@EFFECTS@": ", ".join(eff) or "none",
        "@PARAMETERS@": _param_block(p, meta, "sidewalls" in eff),
        "@MATERIAL_TANGENTIAL@": _TANGENTIAL if "friction" in eff else _NO_TANGENTIAL,
        "@MATERIAL_COMMENT@": "" if "friction" in eff else _NO_TANGENTIAL_COMMENT,
        "@RESET_TANGENTIAL@": _RESET_TANGENTIAL if "friction" in eff else "",
        "@BUILD_BLOCK_ROTATION@": "" if "friction" in eff else _BLOCK_ROTATION,
        "@BUILD_WALL_MATERIAL@": _WALL_MATERIAL if "sidewalls" in eff else "",
        "@BUILD_WALLS@": _WALLS if "sidewalls" in eff else "",
        "@ESCAPE_WALLS@": _ESCAPE_WALLS if "sidewalls" in eff else "",
        "@SNAPSHOT_CONTACTS@": _SNAPSHOT_CONTACTS if "stresses" in eff else "",
        **{k: v[0] if "sidewalls" in eff else v[1] for k, v in _LATERAL.items()},
        "@CONTACT_FUNCTION@": (
            _CONTACT_FUNCTION_HEAD + (_CONTACT_DASHPOT if "friction" in eff else "") + _CONTACT_FUNCTION_TAIL
            if "stresses" in eff else ""
        ),
    }
    text = TEMPLATE.read_text()
    for k, v in subs.items():
        if v == "":  # an effect that is off leaves no line behind
            text = re.sub(rf"^[ \t]*{re.escape(k)}[ \t]*\n", "", text, flags=re.M)
        text = text.replace(k, v)
    # Drop the blank lines left by effects that are off.
    out = []
    for line in text.splitlines():
        if line.strip() == "" and out and out[-1].strip() == "" and len(out) > 1 and out[-2].strip() == "":
            continue
        out.append(line)
    text = "\n".join(out) + "\n"
    left = re.findall(r"@[A-Z_]+@", text)
    if left:
        raise RuntimeError(f"unfilled template placeholders: {sorted(set(left))}")
    return text


def script_digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()
