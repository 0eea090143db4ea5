"""LAMMPS input of a chute scene (Gollin, Berzi & Bowman 2017, Sec. 2.1), effect by effect.

Units d = rho_p = g = 1 (LAMMPS ``units lj`` with d = 1, density 1: a sphere has mass m = pi/6).
Frame = the snapshot frame: x down-slope (periodic), z normal to the base, the floor's top at
z = 0, glued base spheres centred at z = 0.5, sidewalls (if any) at y = 0 and y = l_y. The box is
z in [-1, l_z - 1], the same usable height as the YADE cell (floor top 1 d above its bottom).

Only the effects of `harness.scenarios.Scenario.effects` appear in the input:

- ``bumpy_base``: atom type 2 (glued spheres), *not integrated* (no fix on them), base-base
  pairs excluded from the neighbour list. Absent: a single atom type and no base group.
- ``friction`` (mu > 0): ``gran/hooke/history`` with k_t = 2/7 k_n, gamma_t = 2/7 gamma_n,
  dampflag 1, and ``fix nve/sphere`` (rotations integrated). Absent: ``gran/hooke`` with no
  tangential terms and ``fix nve`` (rotations not integrated, like YADE's blocked DOFs).
- ``sidewalls``: y non-periodic and ``fix wall/gran ... yplane 0 l_y`` with mu_wall. Absent:
  y periodic, no side fix.
- ``stresses``: ``compute pair/local`` + ``property/local`` (touching pairs only), the walls'
  ``contacts`` per-atom output, and a local dump next to each atom dump. Absent: atom dumps only.

Contact mapping (see `LammpsContact`): LAMMPS's
granular damping is *per unit reduced mass*, F = -m_eff gamma v, with m_eff = m_i m_j/(m_i + m_j)
from the atoms' masses. YADE's pair damping c_n of `harness.dem.contact.ContactParameters` is a
force per velocity, so gamma_n = c_n/(m/2). Because the glued base atoms are left un-integrated
(not ``fix freeze``, which would make LAMMPS use m_eff = m and double their damping), a
particle-base contact has the same k_n and the same *force* c_n v as a particle-particle one and
the true reduced mass m of a collision with an immovable sphere: exactly YADE's convention for
fixed bodies (`harness.dem.contact`, "reduced mass m, not m/2"). ``limit_damping`` drops the
attractive normal force, like YADE's ViscEl law, so the same clipped-law c_n applies.

``fix wall/gran`` (floor, sidewalls) uses m_eff = m and in this LAMMPS version rejects
``limit_damping``: its unclipped dashpot is chosen so that the particle-wall restitution equals
YADE's clipped one, restitution(k_n, c_n, m); its contact time is then slightly longer (measured
by `harness.dem.lammps.calibrate`). Tangential caveat: LAMMPS caps spring + dashpot together at
mu F_n, YADE caps the spring and drops the dashpot while sliding.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..contact import MASS, gamma_for_restitution, restitution
from harness import base_layer
from harness.scenarios import INITIAL_SPACING

#: Atom types.
FLOWING_TYPE, BASE_TYPE = 1, 2
#: Neighbour skin (d): 0.1 was the fastest measured here (lammps_notes.md).
SKIN = 0.1
#: The floor top is 1 d above the bottom of the box, as in the YADE cell (Z0 = 1).
Z_FLOOR_BELOW = 1.0
#: Significant digits of floats in dumps (overlaps are ~1e-4 d; positions ~10 d).
DUMP_FORMAT = "%.12g"


@dataclass(frozen=True)
class LammpsContact:
    """LAMMPS granular coefficients equivalent to YADE's pair parameters.

    ``kn``, ``kt``: pair stiffnesses (force/length, same in both codes). ``gamma_n``, ``gamma_t``:
    pair-style damping per unit reduced mass (1/time) = c/(m/2). ``wall_gamma_n``,
    ``wall_gamma_t``: ``fix wall/gran`` damping per unit particle mass, unclipped, for the same
    particle-wall restitution as YADE's clipped law. ``mu``, ``mu_wall``: Coulomb coefficients
    (floor box: mu, as YADE's floor is of particle material; sidewalls: min(mu, mu_wall), YADE's
    pair friction angle). ``dt``: time step (YADE's t_c/50). ``tangential``: friction effect on.
    """

    kn: float
    kt: float
    gamma_n: float
    gamma_t: float
    wall_gamma_n: float
    wall_gamma_t: float
    mu: float
    mu_wall: float
    dt: float
    tangential: bool

    @classmethod
    def from_yade(cls, contact, mu_wall: float | None = None) -> "LammpsContact":
        """Map `harness.dem.contact.ContactParameters` (YADE pair values) to LAMMPS."""
        m_pair = MASS / 2.0
        e_wall = restitution(contact.kn, contact.gn, MASS, clipped=True)  # YADE: wall m_eff = m
        cw = gamma_for_restitution(e_wall, contact.kn, MASS, clipped=False)
        tangential = contact.mu > 0.0 and contact.kt > 0.0
        mw = contact.mu_wall if mu_wall is None else mu_wall
        return cls(
            kn=contact.kn, kt=contact.kt if tangential else 0.0,
            gamma_n=contact.gn / m_pair, gamma_t=contact.gt / m_pair if tangential else 0.0,
            wall_gamma_n=cw / MASS,
            # the tangential wall dashpot keeps YADE's ratio gamma_t/gamma_n = 2/7 of the wall's normal one
            wall_gamma_t=(cw / MASS) * (contact.gt / contact.gn) if tangential and contact.gn > 0 else 0.0,
            mu=contact.mu, mu_wall=min(contact.mu, mw) if tangential else 0.0, dt=contact.dt,
            tangential=tangential,
        )

    def to_dict(self) -> dict:
        return asdict(self)


# ------------------------------------------------------------------ initial configuration
def initial_state(scenario) -> dict[str, np.ndarray]:
    """Positions (snapshot frame) and velocities of the base (first) and flowing spheres at rest
    on a loose lattice. The base is the scene's one glued layer (`harness.base_layer.generate`);
    the lattice jitter and velocities continue its random stream, as the YADE script does."""
    layer = base_layer.generate(scenario)
    base = np.array(layer.xy)
    rng = base_layer.continue_stream(layer)
    lx, ly, walls = scenario.lx, scenario.ly, scenario.sidewalls
    nx = int(math.floor(lx / INITIAL_SPACING))
    ny = int(math.floor((ly - (0.2 if walls else 0.0)) / INITIAL_SPACING))
    ylo = 0.6 if walls else 0.5 * ly / ny
    dy = (ly - 1.2) / max(ny - 1, 1) if walls else ly / ny
    pos = np.zeros((scenario.n_flowing, 3))
    vel = np.zeros((scenario.n_flowing, 3))
    for k in range(scenario.n_flowing):
        i, j, layer = k % nx, (k // nx) % ny, k // (nx * ny)
        pos[k] = np.array([(i + 0.5) * lx / nx, ylo + j * dy, 1.6 + layer * INITIAL_SPACING]) + rng.uniform(
            -0.03, 0.03, 3)
        vel[k] = rng.normal(0.0, 0.1, 3)
    bpos = np.column_stack([base, np.full(len(base), 0.5)]) if len(base) else np.zeros((0, 3))
    return {"base_pos": bpos, "pos": pos, "vel": vel}


def box_bounds(scenario) -> tuple[tuple[float, float], ...]:
    """LAMMPS box: x periodic [0, l_x]; y [0, l_y] periodic, or with 1 d margins beyond the
    sidewalls (so that an escape is detected before LAMMPS loses the atom); z [-1, l_z - 1]."""
    y = (-1.0, scenario.ly + 1.0) if scenario.sidewalls else (0.0, scenario.ly)
    return (0.0, scenario.lx), y, (-Z_FLOOR_BELOW, scenario.lz - Z_FLOOR_BELOW)


def _xyz(v) -> str:
    return " ".join(repr(float(a)) for a in v)


def state_from_npz(path, scenario) -> dict[str, np.ndarray]:
    """An imported state (``.npz``: ``pos``, ``vel``, ``omega``, ``fixed``; base first, snapshot
    frame; another engine's export or a continuum start) as `data_file`'s state; x wrapped into
    the periodic box. Refuses a state of other particle numbers than the scene's."""
    d = np.load(path)
    fixed = np.asarray(d["fixed"]).astype(bool)
    n_base, n_flow = int(fixed.sum()), int((~fixed).sum())
    if n_base != scenario.n_base or n_flow != scenario.n_flowing:
        raise ValueError(f"state {path}: {n_base} glued and {n_flow} flowing spheres; this scene has "
                         f"{scenario.n_base} and {scenario.n_flowing}")
    pos = np.array(d["pos"], float)
    pos[:, 0] %= scenario.lx
    omega = np.asarray(d["omega"], float) if "omega" in d else np.zeros_like(pos)
    return {"base_pos": pos[fixed], "pos": pos[~fixed], "vel": np.asarray(d["vel"], float)[~fixed],
            "omega": omega[~fixed]}


def data_file(scenario, state: dict | None = None) -> str:
    """``read_data`` text (atom_style sphere): base atoms first (ids 1..n_base), then flowing.
    ``state``: positions and velocities to start from (`state_from_npz`), else `initial_state`."""
    st = initial_state(scenario) if state is None else state
    eff = scenario.effects()
    ntypes = 2 if "bumpy_base" in eff else 1
    (x0, x1), (y0, y1), (z0, z1) = box_bounds(scenario)
    n = scenario.n_base + scenario.n_flowing
    out = [f"LAMMPS data file: scenario {scenario.id}, seed {scenario.seed} (harness.dem.lammps.inputs)", "",
           f"{n} atoms", f"{ntypes} atom types", "",
           f"{_xyz((x0, x1))} xlo xhi", f"{_xyz((y0, y1))} ylo yhi", f"{_xyz((z0, z1))} zlo zhi", "",
           "Atoms # sphere", ""]
    aid = 0
    for p in st["base_pos"]:
        aid += 1
        out.append(f"{aid} {BASE_TYPE} 1.0 1.0 {_xyz(p)}")
    for p in st["pos"]:
        aid += 1
        out.append(f"{aid} {FLOWING_TYPE} 1.0 1.0 {_xyz(p)}")
    out += ["", "Velocities", ""]
    aid = 0
    for _ in st["base_pos"]:
        aid += 1
        out.append(f"{aid} 0 0 0 0 0 0")
    omega = st.get("omega")
    for k, v in enumerate(st["vel"]):
        aid += 1
        out.append(f"{aid} {_xyz(v)} " + ("0 0 0" if omega is None else _xyz(omega[k])))
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------ input blocks
def _f(x: float) -> str:
    return repr(float(x))


def pair_lines(lc: LammpsContact) -> list[str]:
    """The particle-particle (and particle-base) contact law."""
    if lc.tangential:
        return [f"pair_style gran/hooke/history {_f(lc.kn)} {_f(lc.kt)} {_f(lc.gamma_n)} {_f(lc.gamma_t)} "
                f"{_f(lc.mu)} 1 limit_damping",
                "pair_coeff * *"]
    return [f"pair_style gran/hooke {_f(lc.kn)} 0.0 {_f(lc.gamma_n)} 0.0 0.0 0 limit_damping  # frictionless",
            "pair_coeff * *"]


def wall_fix(fix_id: str, group: str, lc: LammpsContact, mu: float, wallstyle: str, contacts: bool) -> str:
    """A ``fix wall/gran`` line (no limit_damping: rejected by this LAMMPS version for walls)."""
    if lc.tangential:
        law = f"hooke/history {_f(lc.kn)} {_f(lc.kt)} {_f(lc.wall_gamma_n)} {_f(lc.wall_gamma_t)} {_f(mu)} 1"
    else:
        law = f"hooke {_f(lc.kn)} 0.0 {_f(lc.wall_gamma_n)} 0.0 0.0 0"
    return f"fix {fix_id} {group} wall/gran {law} {wallstyle}" + (" contacts" if contacts else "")


def build_block(scenario, data_path: str) -> str:
    """Settings that must precede the box, and the initial configuration."""
    walls = "sidewalls" in scenario.effects()
    return "\n".join([
        "units lj",
        "atom_style sphere",
        "atom_modify map array",
        f"boundary p {'f' if walls else 'p'} f",
        "newton off",
        "processors * * 1  # never split the (mostly empty) height",
        f"read_data {data_path}",
    ]) + "\n"


def restart_block(restart_path: str) -> str:
    return f"read_restart {restart_path}\n"


def model_block(scenario, lc: LammpsContact) -> str:
    """Contact law, groups, walls, integrator, observables: everything after build or restart."""
    eff = scenario.effects()
    base, walls, stresses = "bumpy_base" in eff, "sidewalls" in eff, "stresses" in eff
    lines = ["# ---- contact law (harness.dem.lammps.inputs.LammpsContact)"]
    lines += pair_lines(lc)
    lines += [f"neighbor {SKIN} bin"]
    lines += ["neigh_modify delay 0 every 1 check yes" + (f" exclude type {BASE_TYPE} {BASE_TYPE}" if base else "")]
    lines += ["comm_modify vel yes", f"timestep {_f(lc.dt)}"]
    lines += [f"group flow type {FLOWING_TYPE}"]
    if base:
        lines += [f"group base type {BASE_TYPE}  # glued: no integrator, so m_eff = m/2 in the pair law"]
    lines += ["# ---- floor under the glued layer (top at z = 0)",
              wall_fix("floor", "flow", lc, lc.mu, "zplane 0.0 NULL", stresses)]
    if walls:
        lines += ["# ---- flat frictional sidewalls at y = 0 and y = ly",
                  wall_fix("side", "flow", lc, lc.mu_wall, f"yplane 0.0 {_f(scenario.ly)}", stresses)]
    lines += ["# ---- integrator (flowing spheres only)",
              "fix integrate flow nve/sphere" if lc.tangential
              else "fix integrate flow nve  # frictionless: rotations are not integrated"]
    lines += ["# ---- observables",
              "compute kef flow ke",
              'variable t equal "v_t0 + (step - v_s0)*dt"  # LAMMPS resets time at the first run after read_restart',
              "variable stp equal step",
              "variable ke equal c_kef",
              f"variable keper equal c_kef/{scenario.n_flowing}",
              "variable h equal 2.0*xcm(flow,z)-1.0",
              "variable umean equal vcm(flow,x)",
              "variable sps equal elapsed/(cpu+1.0e-9)"]
    esc = f"(z<0.0)||(z>{_f(scenario.lz - Z_FLOOR_BELOW - 1.0)})"
    if walls:
        esc += f"||(y<0.0)||(y>{_f(scenario.ly)})"
    lines += [f'variable escaped atom "{esc}"',
              "compute nesc flow reduce sum v_escaped",
              "variable nesc equal c_nesc"]
    if stresses:
        lines += ["# ---- contacts (touching pairs only" + ("; base-base pairs are not in the list)" if base else ")"),
                  "compute pl all pair/local dist fx fy fz p1 p2 p3 cutoff radius",
                  "compute pr all property/local patom1 patom2 cutoff radius"]
    return "\n".join(lines) + "\n"


def atom_dump_columns(scenario) -> list[str]:
    cols = ["id", "type", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz", "radius", "mass"]
    if "stresses" in scenario.effects():
        cols += [f"f_floor[{k}]" for k in range(1, 8)]
        if scenario.sidewalls:
            cols += [f"f_side[{k}]" for k in range(1, 8)]
    return cols


CONTACT_DUMP_COLUMNS = ["c_pr[1]", "c_pr[2]", "c_pl[1]", "c_pl[2]", "c_pl[3]", "c_pl[4]", "c_pl[5]", "c_pl[6]",
                        "c_pl[7]"]


def gravity_vector(theta_deg: float) -> tuple[float, float, float]:
    th = math.radians(theta_deg)
    return (math.sin(th), 0.0, -math.cos(th))


def clock_lines(t0: float, step0: int) -> list[str]:
    """Simulation time = t0 + (step - step0) dt: the checkpoint carries (t0, step0) itself."""
    return [f"variable t0 equal {_f(t0)}", f"variable s0 equal {int(step0)}"]


def segment_input(scenario, lc: LammpsContact, control: dict, paths: dict, t0: float = 0.0,
                  step0: int = 0) -> str:
    """One segment: build or restart, the model, gravity, logging, halts, run, checkpoint.

    ``control``: the lifecycle's control dict (``action`` build|import|continue, ``load``, ``t_end``,
    ``theta_deg``, ``log_dt``, ``stop_ke``, ``min_t``, ``snapshot_dir``, ``snapshot_dt``,
    ``progress_s``). ``paths``: ``data``, ``energy_csv``, ``restart_out``, ``end_json``,
    ``dump_dir`` (LAMMPS writes there; `harness.dem.lammps.dump` converts) and, optionally,
    ``end_dump`` (the end state's flowing ids and heights, written by the same process as the
    restart, so the layering check needs no second engine start). ``t0``, ``step0``: time and
    step of the checkpoint (0, 0 when building).
    """
    dt = lc.dt
    n_log = max(1, int(round(control["log_dt"] / dt)))
    lines = [f"# segment {control.get('segment', '')} of scenario {scenario.id} (generated by harness.dem.lammps)"]
    if control["action"] in ("build", "import"):
        lines.append(build_block(scenario, paths["data"]))
        if step0:  # an imported state keeps its clock: the step counter continues from it
            lines.append(f"reset_timestep {int(step0)}")
    else:
        lines.append(restart_block(control["load"]))
    lines += clock_lines(t0, step0)
    lines.append(model_block(scenario, lc))
    g = gravity_vector(control["theta_deg"])
    lines.append(f"fix grav flow gravity 1.0 vector {_f(g[0])} {_f(g[1])} {_f(g[2])}")
    lines.append("thermo_style custom step v_t c_kef v_h v_umean v_nesc")
    lines.append(f"thermo {n_log * 50}")
    lines.append("thermo_modify lost error norm no flush yes")
    lines.append(f'fix log all print {n_log} "${{t}},${{ke}},${{h}},${{umean}},${{stp}}" '
                 f'file {paths["energy_csv"]} screen no title "t,KE,h,u_mean,steps"')
    # about every progress_s at ~20 logs/s; capped below LAMMPS's 32-bit step interval
    n_prog = min(n_log * max(1, int(round(control.get("progress_s", 5.0) * 20))), 10**9)
    lines.append(f'fix progress all print {n_prog} "EKT-PROGRESS t=${{t}} iter=${{stp}} sps=${{sps}} KE=${{ke}} '
                 f'h=${{h}} u=${{umean}}" screen yes')
    lines.append(f"fix escape all halt {n_log} v_nesc > 0.5 error continue message yes")
    if control.get("stop_ke") is not None:
        lines.append(f'variable kestop equal "(v_t - v_t0 >= {_f(control.get("min_t", 0.0))}) * '
                     f'(v_keper < {_f(control["stop_ke"])})"')
        lines.append(f"fix kestop all halt {n_log} v_kestop > 0.5 error continue message yes")
    if control.get("snapshot_dir"):
        n_snap = n_log * max(1, int(round(control.get("snapshot_dt", 1.0) / (n_log * dt))))
        d = paths["dump_dir"]
        lines.append(f"dump snapA all custom {n_snap} {d}/atoms.*.dump " + " ".join(atom_dump_columns(scenario)))
        lines.append(f'dump_modify snapA sort id format float {DUMP_FORMAT}')
        if "stresses" in scenario.effects():
            lines.append(f"dump snapC all local {n_snap} {d}/contacts.*.dump " + " ".join(CONTACT_DUMP_COLUMNS))
            lines.append(f'dump_modify snapC format float {DUMP_FORMAT}')
    # ceil: end at or just past t_end (the lifecycle compares t >= t_end - 1e-9)
    lines.append(f'variable nrun equal "ceil(({_f(control["t_end"])} - v_t)/dt - 1.0e-6)"')
    lines.append("run ${nrun}")
    lines.append(f'print """{{"t": $(v_t:%.15g), "iter": $(step), "ke": $(c_kef:%.15g), "h": $(v_h:%.15g), '
                 f'"u_mean": $(v_umean:%.15g), "n_escaped": $(v_nesc), "keper": $(v_keper:%.15g)}}""" '
                 f'file {paths["end_json"]} screen no')
    if paths.get("end_dump"):
        lines.append(f"write_dump flow custom {paths['end_dump']} id z modify sort id format float %.10g")
    lines.append(f"write_restart {paths['restart_out']}")
    return "\n".join(lines) + "\n"


def scene_text(scenario, fidelity_name: str, contact, lc: LammpsContact) -> str:
    """The documented scene (what ``write_script`` stores as the run's script): header,
    parameters, build and model blocks. Segments are generated from the same functions."""
    head = [
        "# Generated by ekt-harness (harness.dem.lammps.inputs) -- do not edit; regenerate instead.",
        f"# Scenario {scenario.id} at fidelity {fidelity_name}: steady inclined chute flow of spheres",
        "# (Gollin, Berzi & Bowman 2017, Sec. 2.1). Units d = rho_p = g = 1 (lj); particle mass m = pi/6.",
        f"# Effects in this scene: {', '.join(scenario.effects()) or 'none'}",
        f"# YADE pair parameters: kn={contact.kn!r} gn={contact.gn!r} kt={contact.kt!r} gt={contact.gt!r} "
        f"mu={contact.mu!r} dt={contact.dt!r}",
        "# LAMMPS: gamma = c/(m/2) per unit reduced mass; glued base atoms not integrated (m_eff = m/2 in",
        "# the pair law = YADE's force c v, true reduced mass m); walls: unclipped, same restitution.",
        f"# Mapping: {LammpsContact.__name__} {lc.to_dict()}",
        "# Each segment = build (read_data) or read_restart + the model block + gravity + run.",
        "",
    ]
    return ("\n".join(head) + build_block(scenario, "init.data") + "\n" + "\n".join(clock_lines(0.0, 0)) + "\n"
            + model_block(scenario, lc))
