"""Continuum fields of one snapshot (paper Sec. 2.2, eqs. 5–17) and the energy-balance terms.

Units d = rho_p = g = 1 (stress in rho_p g d, energy flux in rho_p (g d)^3/2, dissipation rate per
unit volume in rho_p g^3/2 d^1/2). Only flowing particles (``fixed == False``) contribute to the
particle sums; psi is the kernel of :mod:`harness.cg.kernels`.

Fields
------
* rho = sum m_i psi (eq. 6); nu = sum V_i psi with V_i = (4/3) pi r_i^3 (eq. 8).
* M = sum m_i v_i psi (eq. 10), V = M / rho (eq. 11).
* sigma^k = sum m_i C_i C_i psi with C_i = v_i - V(r) the fluctuation about the local mean at the
  field point (eqs. 12–13). Evaluated through the exact identity sum m C C psi =
  sum m v v psi - rho V V after subtracting the snapshot's mean flowing velocity (a Galilean shift
  that leaves C unchanged and keeps the cancellation small).
* sigma^c (eq. 14) = sum_contacts F ⊗ b ∫_0^1 psi(r - r_0 + s b) ds, with F the force on the
  flowing particle at r_0 and b its branch vector: b = r_i - r_j (image of j) for two flowing
  particles, b = r_i - c (c = contact point) for a flowing particle touching a fixed particle or a
  wall (the second sum of eq. 14: the stress ends at the contact point). Fixed–fixed contacts are
  ignored. Index convention: sigma_ab = sum F_a b_b, compression positive; the momentum balance
  reads ∂_b sigma_ab = rho g_a + f_a (f: the force density the base exerts, at its contact
  points), so in a chute sigma_xz < 0.
* ``s`` = -sigma_xz: EKT's shear stress (eqs. 19, 22) is positive when the flow moves down-slope
  faster above than below; this sign choice lives here and nowhere else.
* p = tr(sigma)/3 (eq. 15); T = tr(sigma^k)/(3 rho) (eq. 16); Txx, Tyy, Tzz = sigma^k_aa / rho
  (the components of T: the top layer is anisotropic); Ef = tr(sigma^k)/2 = (3/2) rho T, the
  translational fluctuation energy per unit volume (always uncorrected, see below).
* Q_z (eq. 20's Q): fluctuation-energy flux, kinetic part ``Qz_k`` = 1/2 sum m C^2 C_z psi plus
  collisional part ``Qz_c`` = sum_contacts (F · C̄) b_z ∫psi ds with C̄ = 1/2 (v_i + v_j) - V(r)
  for flowing pairs (the Irving–Kirkwood / Babic 1997 / Glasser & Goldhirsch 2001 form: work
  done across the contact at the mean of the two velocities, fluctuations about the local mean
  at the field point) and C̄ = v_i - V(r) for contacts with fixed particles/walls (the boundary
  does not move, so the power crossing the segment from r_i to the contact point is F · v_i).
  Sign: Q_z > 0 is energy flowing up (+z), as EKT's Q = -f4 T^1/2 T' - f5 T^3/2 nu' (eq. 24);
  Q_z < 0 means energy flows down (into the base).
* ``Qz_eq9``: the paper's eq. 9 as printed, 1/2 sum m |v|^2 v_z psi with *total* velocities (lab
  frame, kinetic only) = Qz_k + V_a sigma^k_az + (rho |V|^2/2 + Ef) V_z: not a fluctuation-energy
  flux (its V_x sigma^k_xz part is the mean-flow work of the kinetic shear stress, < 0 in a chute)
  and without the collisional transport that dominates in dense flow; kept to compare with the
  paper's measured Q_b.
* ``Gamma`` (eq. 20's Gamma): translational fluctuation-energy loss per unit volume in contacts,
  Gamma = sum_pairs -F_ij · (v_i - v_j) 1/2 [psi(r - r_i) + psi(r - r_j)]
        + sum_base  -F · (v_i - V(r)) psi(r - c)
  (F on i from j; a fixed particle or wall does not move). The pair loss is shared by the two
  centres and the base loss sits at the contact point c: with this placement the kernel-weighted
  translational energy of each snapshot obeys, exactly,
      ∂_t Ef + ∂_z (Ef V_z) = -∂_z Q_z + prod - Gamma,   prod = -sigma_az ∂_z V_a,
  because the same contact power written as F·(v_i psi_i - v_j psi_j) splits into the collisional
  flux above (a divergence, via psi_i - psi_j = -∂_z(b_z ∫psi ds)) plus this Gamma, and the base
  force density times V is the slip work that the momentum balance hands to the mean flow. (A
  Gamma spread along the branch like sigma^c differs from this by a divergence of relative size
  ~ b^2/(12 w^2) and would not close the balance point by point.) -F·(v_i - v_j) is the work of the
  total contact force on the translational motion: the energy dissipated in the contact, plus the
  rate of elastic energy stored in it (which averages out in a steady state), plus the energy
  passed on to rotation (balanced by rotational dissipation in a steady state; EKT's T is
  translational only). The contact force must be the one the particles felt, dashpots included:
  LAMMPS's pair/local forces are; YADE's stored shearForce is elastic only, and the snapshot
  writer adds the tangential dashpot back (yade_scripts), else Gamma would miss its work.
* ``Gamma_base``: the base-contact part of Gamma (second sum). ``fbx``: f_x, the x force density the
  base (fixed particles, walls) exerts on the flow, sum_base F_x psi(r - c); ∫ fbx dz is the basal
  drag per unit area (-s at the base for a steady flow). ``fbz``: the same for z (∫ fbz dz is the
  normal load the base carries: σ_zz at the base). ``Pb`` = -sum_base F·v psi(r - c), with the
  lab-frame v: the power density the flow loses in base contacts (∫ Pb dz = ``base_power`` of
  :func:`boundary_work`); Pb = Gamma_base - V·f_b in each snapshot, i.e. the base's dissipation
  minus the work its force density does on the mean flow (the slip work, -V·f_b > 0).
* ``prod`` = -sigma_az ∂_z V_a (summed over a), the production of each snapshot (the time mean of a
  product, not the product of time means); it uses the *uncorrected* kinetic stress, as does Ef,
  so that the balance above is exact with ``correct_scale`` too. In ``yz`` mode only the z
  derivatives enter (the spanwise-averaged balance there also has sidewall terms not formed here).
* ``budget_defect`` = Q_z(z) - Q_z(z_0) - int_{z_0}^{z} (prod - Gamma) dz' (z_0 the grid bottom,
  trapezoid rule on the grid): by the balance above it is -int_{z_0}^{z} (∂_t Ef + ∂_z(Ef V_z)) dz'
  in each snapshot, so its time mean (with its standard error, which carries the correlations
  between the terms) tests the budget; the trapezoid error is ~ h^2/(12 w^2) of the local terms.
* gamma_dot = ∂V_x/∂z by the *analytic* derivative of the kernel ratio,
  (∂_z M_x - V_x ∂_z rho)/rho with ∂_z of the Gaussian (no finite difference, no grid dependence).
* Scale correction (eq. 17, option ``correct_scale``): for V linear over the kernel width the
  kernel adds rho w^2 Σ_k ∂_k V_a ∂_k V_b (k over resolved axes) to sigma^k_ab; this is subtracted.
  For V = (V_x(z), 0, 0) it is rho gamma_dot^2 w^2 on sigma_xx, i.e. p and T decrease by
  rho gamma_dot^2 w^2 / 3 and gamma_dot^2 w^2 / 3: exactly eq. 17 of the paper on the trace
  (the paper writes it as an isotropic subtraction; the tensor form puts it where the kernel put
  it, on xx, and leaves syy, szz, sxz unchanged).

In ``yz`` mode the kernel densities, sigma^k (about the local V(y, z)), the correction, sigma^c,
Q_z and Gamma are formed on the (y, z) grid and then averaged over y in [b, L_y - b]
(b = ``wall_band``, default 2 d: the paper's exclusion of measurements within two diameters of
the walls; Simpson's rule on nodes spaced <= w/2); V, T, p and gamma_dot are formed from the
averaged densities (V = <M>/<rho>, T = tr<sigma^k>/(3<rho>)).

Ratio fields (:data:`RATIO_FIELDS`: V, T and its components, gamma_dot) are formed from the
densities of :data:`MOMENTS` by :func:`ratio_fields`, the one home of those divisions. They are NaN
where rho < 1e-10 max(rho) (no particle within ~6.8 w: the ratio is not resolved in double precision
there). A time average (:mod:`harness.cg.averaging`) applies the same function to the time means of
the moments (V = <rho V>/<rho>, T = <tr sigma^k>/(3<rho>): the density-weighted, Favre, mean), so a
point that is empty in some snapshots has a ratio wherever its mean density is non-zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..snapshot import WALL_BAND, WALL_ID, Snapshot, interior_y
from .kernels import Kernel1D, Kernel2D, Lattice, LatticeKernel1D

FIELDS = ("nu", "rho", "vx", "vy", "vz", "T", "p", "sxx", "syy", "szz", "sxz", "Qz", "gamma_dot",
          "s", "Txx", "Tyy", "Tzz", "Ef", "Qz_k", "Qz_c", "Gamma", "Gamma_base", "fbx", "prod", "budget_defect",
          "Qz_eq9", "fbz", "Pb")
#: fields that need contact data (NaN when a snapshot has no contact keys)
CONTACT_FIELDS = ("p", "sxx", "syy", "szz", "sxz", "Qz", "s", "Qz_c", "Gamma", "Gamma_base", "fbx", "prod",
                  "budget_defect", "fbz", "Pb")
AXES = ("z", "yz")
#: ratio fields (V, T, gamma_dot) are NaN where rho <= EMPTY * max(rho) over the grid
EMPTY = 1e-10
#: the fields that are ratios of densities (:func:`ratio_fields`)
RATIO_FIELDS = ("vx", "vy", "vz", "T", "gamma_dot", "Txx", "Tyy", "Tzz")
#: the densities the ratio fields are formed from (lab-frame momentum P = rho V and its z derivative)
MOMENTS = ("rho", "Px", "Py", "Pz", "drho_z", "dPx_z", "sk_xx", "sk_yy", "sk_zz")
#: the default grid reaches this many w beyond the outermost flowing centre (Phi(-6) = 1e-9)
GRID_REACH = 6.0

__all__ = ["FIELDS", "CONTACT_FIELDS", "AXES", "EMPTY", "RATIO_FIELDS", "MOMENTS", "ratio_fields", "CGSpec", "default_z", "coarse_grain_snapshot",
           "boundary_work", "BOUNDARY_SCALARS"]


@dataclass(frozen=True)
class CGSpec:
    """What to coarse-grain: ``axis`` "z" or "yz", Gaussian std ``w`` > 0 (in d), ``points``
    z-points, ``z_range`` (zmin, zmax) or None (:func:`default_z`), ``correct_scale`` (eq. 17),
    ``wall_band`` excluded next to each sidewall in ``yz`` mode (default 2 d; with periodic y the
    whole period is averaged and no band is excluded). ``method`` "auto" uses the exact lattice
    expansion (:class:`harness.cg.kernels.Lattice`) on a uniform z grid in ``z`` mode; "direct"
    evaluates the full (points x particles) kernel tables (the two agree to ~1e-14; "direct" is
    the reference)."""

    axis: str = "z"
    w: float = 1.0
    points: int = 400
    z_range: tuple[float, float] | None = None
    correct_scale: bool = False
    wall_band: float = WALL_BAND
    method: str = "auto"

    def __post_init__(self) -> None:
        if self.method not in ("auto", "direct"):
            raise ValueError(f"method must be 'auto' or 'direct', got {self.method!r}")
        if self.axis not in AXES:
            raise ValueError(f"axis must be one of {AXES}, got {self.axis!r}")
        try:
            w = float(self.w)
        except (TypeError, ValueError):
            w = float("nan")
        if not (math.isfinite(w) and w > 0):
            raise ValueError(f"w (kernel width) must be a finite number > 0, got {self.w!r}")
        object.__setattr__(self, "w", w)
        if int(self.points) != self.points or self.points < 2:
            raise ValueError(f"points must be an integer >= 2, got {self.points!r}")
        if self.z_range is not None:
            lo, hi = self.z_range
            if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
                raise ValueError(f"z_range must be finite with zmax > zmin, got {self.z_range!r}")
        if not (math.isfinite(self.wall_band) and self.wall_band >= 0):
            raise ValueError(f"wall_band must be >= 0, got {self.wall_band!r}")


def default_range(snap: Snapshot, w: float) -> tuple[float, float]:
    """Default (zmin, zmax): from the lower of the lowest particle bottom and the lowest flowing
    centre - 6 w, to the higher of the highest flowing top + 2 w and the highest flowing centre
    + 6 w: the grid covers the kernel's support (mass lost beyond it: Phi(-6) = 1e-9 per side)."""
    z, r = snap.pos[:, 2], snap.radius
    flow = ~snap.fixed
    lo = float(np.min(z - r))
    if not flow.any():
        return lo, float(np.max(z + r))
    zf = z[flow]
    lo = min(lo, float(zf.min()) - GRID_REACH * w)
    hi = max(float(np.max((z + r)[flow])) + 2.0 * w, float(zf.max()) + GRID_REACH * w)
    return lo, hi


def default_z(snap: Snapshot, spec: CGSpec) -> np.ndarray:
    """The z grid: ``spec.z_range`` or :func:`default_range`, ``spec.points`` uniform points."""
    lo, hi = spec.z_range if spec.z_range is not None else default_range(snap, spec.w)
    return np.linspace(lo, hi, int(spec.points))


# ----------------------------------------------------------------------------- contacts

def _contact_terms(snap: Snapshot, u: np.ndarray):
    """Segments of eq. 14 with the force on the flowing end and the point sources of Gamma.

    Returns (p0, p1, F, vel, pair, x_pt, c_pt): p0 (flowing centre), p1 (other end), F (on the
    flowing end), b = p0 - p1, vel the velocity whose power crosses the segment (u: shifted v);
    ``pair`` the pair-contact loss assigned to each particle; the base point sources x_pt (contact
    points) with columns c_pt = [-F·u, F_x, F_y, F_z]."""
    i, j = snap.id1, snap.id2
    wall = j == WALL_ID
    jj = np.where(wall, 0, j)
    fi = snap.fixed[i]
    fj = np.where(wall, True, snap.fixed[jj])
    img_j = snap.pos[jj] + snap.shift
    a = ~fi & ~fj  # both flowing: segment centre i -> image of j, mean velocity of the pair
    bnd1 = ~fi & fj  # i flowing, j fixed or wall: centre i -> contact point
    bnd2 = fi & ~fj  # i fixed, j flowing: centre of j's image -> contact point, force on j = -F
    p0 = np.concatenate([snap.pos[i[a]], snap.pos[i[bnd1]], img_j[bnd2]])
    p1 = np.concatenate([img_j[a], snap.contact_point[bnd1], snap.contact_point[bnd2]])
    F = np.concatenate([snap.force[a], snap.force[bnd1], -snap.force[bnd2]])
    vel = np.concatenate([0.5 * (u[i[a]] + u[jj[a]]), u[i[bnd1]], u[jj[bnd2]]])
    # Gamma: pair loss -F·(v_i - v_j), half at each centre (summed per particle: an image of j has
    # j's kernel, since x is integrated and periodic resolved axes sum all images); base loss at
    # the contact point
    half = -0.5 * np.einsum("ij,ij->i", snap.force[a], u[i[a]] - u[jj[a]])
    pair = np.bincount(i[a], weights=half, minlength=snap.n_particles) + np.bincount(
        jj[a], weights=half, minlength=snap.n_particles)
    Fb = np.concatenate([snap.force[bnd1], -snap.force[bnd2]])
    ub = np.concatenate([u[i[bnd1]], u[jj[bnd2]]])
    x_pt = np.concatenate([snap.contact_point[bnd1], snap.contact_point[bnd2]])
    c_pt = np.column_stack([-np.einsum("ij,ij->i", Fb, ub), Fb])
    return p0, p1, F, vel, pair, x_pt, c_pt


#: The kernel-free base scalars of `boundary_work` (per unit basal area, time-averaged like the fields).
BOUNDARY_SCALARS = ("base_power", "base_drag", "base_load", "base_slip_power", "base_fluct_power")


def boundary_work(snap: Snapshot) -> dict[str, float]:
    """Kernel-free scalars of the base (fixed particles and walls) per unit basal area L_x L_y,
    F the force on the flowing particle in each base contact, v its (lab-frame) velocity; the
    base does not move:

    - ``base_power`` = -sum F·v: the power the flow loses in base contacts (their dissipation,
      plus the rate of their elastic storage, which averages out in a steady state);
    - ``base_drag`` = -sum F_x: the basal shear traction s_b (sin θ times the weight per area in
      a steady flow); ``base_load`` = sum F_z: the basal normal traction (cos θ times it);
    - ``base_slip_power`` = -sum F_x v_x: the work the basal traction takes from the mean flow, the
      slip work s_b u_b of a sharp interface with u_b = base_slip_power / base_drag (the slip
      velocity weighted by the base's drag, the only one whose product with s_b is that work);
    - ``base_fluct_power`` = sum (F_y v_y + F_z v_z) = base_slip_power - base_power: the
      fluctuation energy the base contacts give the flow at the contacts (its sign is a
      measurement: a bumpy base can agitate the flow or take its agitation). Slip work - base
      dissipation = this then holds by construction, as in Richman's eq. 40, and each term is a
      measurement, not a kernel value at z_b.

    NaN without contact data."""
    if not snap.has_contacts:
        return {k: float("nan") for k in BOUNDARY_SCALARS}
    i, j = snap.id1, snap.id2
    wall = j == WALL_ID
    jj = np.where(wall, 0, j)
    fi, fj = snap.fixed[i], np.where(wall, True, snap.fixed[jj])
    b1, b2 = ~fi & fj, fi & ~fj
    F = np.concatenate([snap.force[b1], -snap.force[b2]])
    v = np.concatenate([snap.vel[i[b1]], snap.vel[jj[b2]]])
    area = float(snap.box[0] * snap.box[1])
    fx_vx = float(np.dot(F[:, 0], v[:, 0]))
    fluct = float(np.dot(F[:, 1], v[:, 1]) + np.dot(F[:, 2], v[:, 2]))
    return {"base_power": float(-np.einsum("ij,ij->", F, v) / area), "base_drag": float(-F[:, 0].sum() / area),
            "base_load": float(F[:, 2].sum() / area), "base_slip_power": -fx_vx / area,
            "base_fluct_power": fluct / area}


# ----------------------------------------------------------------------------- fields

def _local_fields(snap: Snapshot, kern, spec: CGSpec) -> dict[str, np.ndarray]:
    """Kernel densities at every grid point: rho, nu, M, sigma^k (optionally corrected),
    sigma^c, q_z, Gamma, production and the z-gradients of rho and M_x. Arrays have the grid's
    shape."""
    flow = ~snap.fixed
    pos, m = snap.pos[flow], snap.mass[flow]
    u0 = (m[:, None] * snap.vel[flow]).sum(0) / m.sum() if flow.any() else np.zeros(3)
    u = snap.vel - u0  # Galilean shift: C = v - V is unchanged
    uf = u[flow]
    vol = (4.0 / 3.0) * math.pi * snap.radius[flow] ** 3
    ux, uy, uz = uf.T
    u2 = ux * ux + uy * uy + uz * uz
    mom = np.column_stack([m, vol, m * ux, m * uy, m * uz, m * ux * ux, m * uy * uy, m * uz * uz,
                           m * ux * uy, m * ux * uz, m * uy * uz, m * u2 * uz])
    dmom = np.column_stack([m, m * ux, m * uy, m * uz])
    seg = pts = None
    if snap.has_contacts:
        p0, p1, F, cv, pair, x_pt, c_pt = _contact_terms(snap, u)
        mom = np.column_stack([mom, pair[flow]])
        b = p0 - p1
        coef = np.column_stack([F[:, 0] * b[:, 0], F[:, 1] * b[:, 1], F[:, 2] * b[:, 2], F[:, 0] * b[:, 2],
                                F[:, 1] * b[:, 2], (F * cv).sum(1) * b[:, 2]])
        seg, pts = (p0, p1, coef), (x_pt, c_pt)
    dens, grad, sc, pt = kern.evaluate(pos, mom, dmom, seg, pts)
    rho = dens[0]
    # where rho < EMPTY max(rho) (no particle within ~6.8 w) the ratio M / rho is not resolved in
    # double precision: V = 0 there keeps sigma^k, q^k at their (negligible) raw sums
    empty = rho <= EMPTY * np.max(rho)
    with np.errstate(divide="ignore", invalid="ignore"):
        V = np.where(empty, 0.0, dens[2:5] / np.where(empty, 1.0, rho))
        S = {"xx": dens[5], "yy": dens[6], "zz": dens[7], "xy": dens[8], "xz": dens[9], "yz": dens[10]}
        ab = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
        sk = {c: S[c] - rho * V[a] * V[b] for c, (a, b) in ab.items()}
        raw = dict(sk)
        # kinetic flux 1/2 sum m C^2 C_z psi expanded in moments of u about V(r)
        Vz = V[2]
        trS = S["xx"] + S["yy"] + S["zz"]
        S_z = (S["xz"], S["yz"], S["zz"])
        qk = 0.5 * (dens[11] - Vz * trS - 2.0 * sum(V[a] * S_z[a] for a in range(3))
                    + 2.0 * rho * Vz * (V[0] ** 2 + V[1] ** 2 + V[2] ** 2))
        dV = {k: np.where(empty, 0.0, (g[1:4] - V * g[0]) / np.where(empty, 1.0, rho)) for k, g in grad.items()}
        if spec.correct_scale:
            w2 = spec.w**2
            for c, (a, b) in ab.items():
                sk[c] = sk[c] - rho * w2 * sum(d[a] * d[b] for d in dV.values())
    out = {"rho": rho, "nu": dens[1], "Mx": dens[2], "My": dens[3], "Mz": dens[4],
           "drho_z": grad["z"][0], "dMx_z": grad["z"][1], "qk": qk,
           "Ef": 0.5 * (raw["xx"] + raw["yy"] + raw["zz"])}
    VL = [V[a] + u0[a] for a in range(3)]  # lab-frame mean velocity (eq. 9 is not Galilean invariant)
    out["q9"] = (qk + VL[0] * raw["xz"] + VL[1] * raw["yz"] + VL[2] * raw["zz"]
                 + (0.5 * rho * (VL[0] ** 2 + VL[1] ** 2 + VL[2] ** 2) + out["Ef"]) * VL[2])
    out.update({f"sk_{c}": v for c, v in sk.items()})
    if sc is not None:
        out.update({"sc_xx": sc[0], "sc_yy": sc[1], "sc_zz": sc[2], "sc_xz": sc[3]})
        with np.errstate(invalid="ignore"):
            out["qc"] = sc[5] - (V[0] * sc[3] + V[1] * sc[4] + V[2] * sc[2])
            gb = pt[0] + V[0] * pt[1] + V[1] * pt[2] + V[2] * pt[3]
            out["Gamma_base"], out["Gamma"], out["fbx"], out["fbz"] = gb, dens[12] + gb, pt[1], pt[3]
            out["Pb"] = pt[0] - (u0[0] * pt[1] + u0[1] * pt[2] + u0[2] * pt[3])
            dz = dV["z"]
            out["prod"] = -((raw["xz"] + sc[3]) * dz[0] + (raw["yz"] + sc[4]) * dz[1] + (raw["zz"] + sc[2]) * dz[2])
    else:
        nan = np.full_like(rho, np.nan)
        out.update({k: nan for k in ("sc_xx", "sc_yy", "sc_zz", "sc_xz", "qc", "Gamma_base", "Gamma", "fbx", "fbz", "Pb",
                                     "prod")})
    out["u0x"] = u0[0]
    out["u0y"] = u0[1]
    out["u0z"] = u0[2]
    return out


def moments(loc: dict[str, np.ndarray]) -> np.ndarray:
    """The :data:`MOMENTS` of (spanwise-averaged) densities, stacked in that order: linear in the
    particle sums, so their time mean is the moment of the time-mean densities."""
    P = [loc[f"M{a}"] + loc["rho"] * loc[f"u0{a}"] for a in "xyz"]
    dPx = loc["dMx_z"] + loc["drho_z"] * loc["u0x"]
    return np.stack([loc["rho"], *P, loc["drho_z"], dPx, loc["sk_xx"], loc["sk_yy"], loc["sk_zz"]])


def ratio_fields(m: np.ndarray) -> dict[str, np.ndarray]:
    """The :data:`RATIO_FIELDS` from stacked :data:`MOMENTS` (one snapshot's, or time means):
    V = P / rho (eq. 11), T = tr sigma^k / (3 rho) (eq. 16), T_aa = sigma^k_aa / rho and
    gamma_dot = ∂_z V_x = (∂_z P_x - V_x ∂_z rho) / rho; NaN where rho <= EMPTY max(rho)."""
    m = np.asarray(m, float)
    rho_, Px, Py, Pz, drho, dPx, kxx, kyy, kzz = m
    rho = np.where(rho_ > EMPTY * np.max(rho_, axis=-1, keepdims=True), rho_, np.nan)  # NaN: undefined
    with np.errstate(divide="ignore", invalid="ignore"):
        vx = Px / rho
        return {"vx": vx, "vy": Py / rho, "vz": Pz / rho, "T": (kxx + kyy + kzz) / (3.0 * rho),
                "gamma_dot": (dPx - vx * drho) / rho, "Txx": kxx / rho, "Tyy": kyy / rho, "Tzz": kzz / rho}


def _final_fields(loc: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Profile columns (:data:`FIELDS`) from (spanwise-averaged) densities, and their stacked
    :data:`MOMENTS`."""
    mom = moments(loc)
    with np.errstate(divide="ignore", invalid="ignore"):
        trk = loc["sk_xx"] + loc["sk_yy"] + loc["sk_zz"]
        trc = loc["sc_xx"] + loc["sc_yy"] + loc["sc_zz"]
        sxz = loc["sk_xz"] + loc["sc_xz"]
        out = {
            "nu": loc["nu"], "rho": loc["rho"],
            "p": (trk + trc) / 3.0,
            "sxx": loc["sk_xx"] + loc["sc_xx"], "syy": loc["sk_yy"] + loc["sc_yy"],
            "szz": loc["sk_zz"] + loc["sc_zz"], "sxz": sxz,
            "Qz": loc["qk"] + loc["qc"],
            "s": -sxz,
            "Ef": loc["Ef"], "Qz_k": loc["qk"], "Qz_c": loc["qc"],
            "Gamma": loc["Gamma"], "Gamma_base": loc["Gamma_base"], "fbx": loc["fbx"], "prod": loc["prod"],
            "Qz_eq9": loc["q9"], "fbz": loc["fbz"], "Pb": loc["Pb"],
        }
    out.update(ratio_fields(mom))
    return out, mom


def _span_nodes(snap: Snapshot, spec: CGSpec):
    """y nodes and Simpson weights (summing to 1) of the spanwise average: periodic y, the
    midpoints of the fewest (at least 8) equal cells no wider than w/2; between sidewalls, the
    coarsest odd Simpson grid (at least 3 nodes) over the interior with spacing <= w/2."""
    Ly = float(snap.box[1])
    h = 0.5 * spec.w
    if snap.periodic[1]:
        n = max(8, int(math.ceil(Ly / h)))
        return (np.arange(n) + 0.5) * (Ly / n), np.full(n, 1.0 / n)
    lo, hi = interior_y(snap, spec.wall_band)
    n = max(3, int(math.ceil((hi - lo) / h)) + 1)
    n += (n + 1) % 2  # odd for Simpson
    y = np.linspace(lo, hi, n)
    wts = np.ones(n)
    wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
    return y, wts / wts.sum()


def uses_lattice(z: np.ndarray, spec: CGSpec) -> bool:
    """Whether :func:`coarse_grain_snapshot` takes the lattice path for grid ``z``."""
    dz = np.diff(z)
    uniform = z.size > 2 and np.all(dz > 0) and np.ptp(dz) <= 1e-9 * dz[0]
    return bool(spec.axis == "z" and uniform and spec.method == "auto" and Lattice.fits(z, spec.w))


def coarse_grain_snapshot(snap: Snapshot, spec: CGSpec, z: np.ndarray | None = None,
                          lattice: Lattice | None = None, with_moments: bool = False):
    """All profile fields (:data:`FIELDS`) of one snapshot on the z grid (default
    :func:`default_z`); in ``yz`` mode spanwise averaged over the band of :class:`CGSpec`.
    ``lattice``: a :class:`~harness.cg.kernels.Lattice` built for (z, w) to reuse across
    snapshots (else one is built when the lattice path applies). Returns the dict of fields, or
    with ``with_moments`` the pair (fields, stacked :data:`MOMENTS`) a time average needs."""
    z = default_z(snap, spec) if z is None else np.asarray(z, float)
    if spec.axis == "z":
        if not (snap.periodic[0] and snap.periodic[1]):
            raise ValueError(f"{snap.source}: axis 'z' integrates x and y exactly and needs both periodic "
                             f"(periodic = {snap.periodic.tolist()}); use axis 'yz' with sidewalls")
        kern = LatticeKernel1D(snap, z, spec.w, lattice) if uses_lattice(z, spec) else Kernel1D(snap, z, spec.w)
        loc = _local_fields(snap, kern, spec)
    else:
        if not snap.periodic[0]:
            raise ValueError(f"{snap.source}: axis 'yz' integrates x exactly and needs x periodic")
        y, wts = _span_nodes(snap, spec)
        loc2 = _local_fields(snap, Kernel2D(snap, y, z, spec.w, banded=spec.method == "auto"), spec)
        loc = {k: (np.tensordot(wts, v, axes=(0, 0)) if np.ndim(v) == 2 else v) for k, v in loc2.items()}
    out, mom = _final_fields(loc)
    src = out["prod"] - out["Gamma"]
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (src[1:] + src[:-1]) * np.diff(z))])
    out["budget_defect"] = out["Qz"] - out["Qz"][0] - cum
    return (out, mom) if with_moments else out
