"""The continuum model a scenario calls for: parameters and the effects switched on.

Units d = ρ_p = g = 1. One frozen dataclass, `EKTModel`, is passed to every route, so the
algebraic, BVP and FiPy routes solve exactly the same physics. Each optional effect is a
named field whose default is the paper's printed model; a variant is never a silent change.

>>> m = EKTModel(en=0.7, theta_deg=26.0)
>>> round(m.eps, 5), m.sidewalls
(0.52501, False)
>>> EKTModel(en=1.5, theta_deg=26.0)
Traceback (most recent call last):
...
ValueError: en (restitution) must satisfy 0 < en <= 1; got 1.5
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

from . import constitutive as c
from . import top_closures

#: Mass hold-up per unit basal area of the paper's periodic scene (3500 spheres on 20×10 d).
M_PERIODIC = 3500 * math.pi / 6.0 / 200.0
#: Mass hold-up of the paper's sidewall scene (27500 spheres on 30×66 d).
M_SIDEWALLS = 27500 * math.pi / 6.0 / (30.0 * 66.0)


@dataclass(frozen=True)
class EKTModel:
    """Parameters and effects of steady, fully developed EKT chute flow (units d = ρ_p = g = 1).

    Effects (each off or at the printed default unless named):

    - ``sidewalls``: the spanwise-averaged wall friction term 2(μ_w/l_y) p of eq. 19.
    - ``correlation``: EKT's correlation length L = f0 u′/T^½ (eq. 28) and ε of eq. 27; with
      ``False`` the model is classic kinetic theory (L = d, ε = e_n).
    - ``nu_f``: ν_f in f0 (eq. 29); 0.64 as printed, or ν_c (variant).
    - ``richman_P``: prefactor of Richman's slip condition (eq. 39): "printed" 1/(3√2 J_b) or
      "rederived" 3/(4√2 J_b).
    - ``L_floor``: if set, L ≥ L_floor (in d) everywhere (variant; the paper prints none).
    - ``top``: the top closure, a key of `continuum.top_closures.TOP_CLOSURES` ("printed" as in
      eqs. 36–38, "full_pressure", the hypotheses "printed_cos" and "mfp_ballistic", or
      "measured" with ``top_measured``, a dict of DEM top values, see
      `continuum.top_closures.TOP_MEASURED_KEYS`).
    - ``top_scale``: multiplies the closure's constant c of eq. 36 (1 = as printed); p_t, s_t and
      Q_t follow it.
    - ``top_shear_scale``: multiplies the top shear stress s_t of eq. 37 only (diagnostic variant;
      applied in `continuum.boundary.top_shear` and nowhere else).
    - ``base``: "richman" (eqs. 39–40) or "measured" (u_b, Q_b imposed, paper Fig. 8).
    - ``k_p``, ``k_s``, ``k_gamma``, ``k_q``: calibration factors on the laws of eqs. 21 (f1 and
      f1,ν), 22 (f2), 23 (f3) and 24 (f4 and f5), all 1 as printed; a model variant whose
      factors come from the DEM's pointwise tests (`harness.constitutive_tests`), named by
      ``calibration`` (where they came from). The factors multiply the functions wherever a
      route uses them (`functions`, `f1`, `f2`, `f4`), the base's p_b = f1 T_b included; the
      algebraic route (eqs. 43–50, the printed dense limit) does not take them.
    """

    en: float
    theta_deg: float
    mu: float = 0.45
    nu_c: float = c.NU_C
    holdup: float = M_PERIODIC
    z_b: float = 1.5
    edge_gap: float = 0.4
    sidewalls: bool = False
    mu_w: float = 0.15
    l_y: float = 66.0
    correlation: bool = True
    nu_f: float = c.NU_F
    richman_P: Literal["printed", "rederived"] = "printed"
    L_floor: float | None = None
    top_scale: float = 1.0
    top_shear_scale: float = 1.0
    top_nuT: float = 0.039
    top: str = "printed"
    top_measured: dict[str, float] | None = field(default=None, hash=False)
    base: Literal["richman", "measured"] = "richman"
    u_b_measured: float | None = None
    Q_b_measured: float | None = None
    k_p: float = 1.0
    k_s: float = 1.0
    k_gamma: float = 1.0
    k_q: float = 1.0
    calibration: str | None = None
    extra: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        c.check_en(self.en)
        c.check_mu(self.mu)
        if not (0.0 < self.theta_deg < 90.0):
            raise ValueError(f"theta (inclination, degrees) must satisfy 0 < theta < 90; got {self.theta_deg!r}")
        if not (c.NU_SWITCH < self.nu_c < 1.0):
            raise ValueError(f"nu_c must satisfy {c.NU_SWITCH} < nu_c < 1; got {self.nu_c!r}")
        if not (0.0 < self.holdup <= 1000.0):
            raise ValueError(f"holdup (mass hold-up M per basal area) must satisfy 0 < M <= 1000; got {self.holdup!r}")
        if not (0.0 <= self.z_b <= 10.0):
            raise ValueError(f"z_b (base of the flow, d) must satisfy 0 <= z_b <= 10; got {self.z_b!r}")
        psi = self.psi
        if not (math.pi / 6 - 1e-12 <= psi <= math.pi / 3 + 1e-12):
            raise ValueError(
                f"edge_gap gives bumpiness psi={psi:.4f} rad outside Richman's range [pi/6, pi/3]; "
                "edge_gap must satisfy 0 <= edge_gap <= 0.732"
            )
        if not (0.0 <= self.mu_w <= 2.0):
            raise ValueError(f"mu_w (effective wall friction) must satisfy 0 <= mu_w <= 2; got {self.mu_w!r}")
        if not (self.l_y > 0.0):
            raise ValueError(f"l_y (channel width, d) must be > 0; got {self.l_y!r}")
        if not (self.nu_c <= self.nu_f < 1.0):
            raise ValueError(f"nu_f must satisfy nu_c <= nu_f < 1; got {self.nu_f!r}")
        if self.richman_P not in ("printed", "rederived"):
            raise ValueError(f"richman_P must be 'printed' or 'rederived'; got {self.richman_P!r}")
        if self.L_floor is not None and not (0.0 < self.L_floor <= 10.0):
            raise ValueError(f"L_floor (d) must satisfy 0 < L_floor <= 10 or be unset; got {self.L_floor!r}")
        if not (0.0 < self.top_scale <= 1000.0):
            raise ValueError(f"top_scale must satisfy 0 < top_scale <= 1000; got {self.top_scale!r}")
        if not (0.0 < self.top_shear_scale <= 1000.0):
            raise ValueError(f"top_shear_scale must satisfy 0 < top_shear_scale <= 1000; got {self.top_shear_scale!r}")
        if not (0.0 < self.top_nuT <= 10.0):
            raise ValueError(f"top_nuT must satisfy 0 < top_nuT <= 10; got {self.top_nuT!r}")
        if self.top not in top_closures.TOP_CLOSURES:
            raise ValueError(f"top (closure) must be one of {sorted(top_closures.TOP_CLOSURES)}; got {self.top!r}")
        if self.top == "measured":
            top_closures.check_top_measured(self.top_measured, self.theta)
        elif self.top_measured is not None:
            raise ValueError(f"top_measured is only used with top='measured'; got top={self.top!r}")
        if self.base not in ("richman", "measured"):
            raise ValueError(f"base must be 'richman' or 'measured'; got {self.base!r}")
        if self.base == "measured" and (self.u_b_measured is None or self.Q_b_measured is None):
            raise ValueError("base='measured' needs both u_b_measured and Q_b_measured")
        for name in ("u_b_measured", "Q_b_measured"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite number (any sign); got {v!r}")
        for name in ("k_p", "k_s", "k_gamma", "k_q"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.1 <= v <= 10.0):
                raise ValueError(f"{name} (calibration factor) must satisfy 0.1 <= {name} <= 10; got {v!r}")
        if self.eps >= 1.0:
            raise ValueError("the effective restitution must be < 1 (e_n = 1 with mu = 0 has no dissipation)")

    # ---------------------------------------------------------------- derived quantities
    @property
    def theta(self) -> float:
        """Inclination in radians."""
        return math.radians(self.theta_deg)

    @property
    def eps(self) -> float:
        """Restitution used in f3, f0 and the base dissipation: ε (eq. 27), or e_n in classic KT."""
        return c.epsilon(self.en, self.mu) if self.correlation else self.en

    @property
    def psi(self) -> float:
        """Bumpiness ψ of Richman's base, sin ψ = (d + l)/(2d) with l the mean edge gap."""
        return math.asin(min(1.0, (1.0 + self.edge_gap) / 2.0))

    @property
    def wall_coeff(self) -> float:
        """Coefficient 2 μ_w/l_y of the sidewall term in eq. 19 (0 without sidewalls)."""
        return 2.0 * self.mu_w / self.l_y if self.sidewalls else 0.0

    def effects(self) -> list[str]:
        """Names of the effects this model contains beyond the bare chute (for reports)."""
        out = []
        if self.sidewalls:
            out.append(f"sidewalls(mu_w={self.mu_w}, l_y={self.l_y})")
        out.append("correlation_length" if self.correlation else "classic_kt")
        if self.mu > 0 and self.correlation:
            out.append(f"friction(mu={self.mu})")
        if self.nu_f != c.NU_F:
            out.append(f"nu_f={self.nu_f}")
        if self.richman_P != "printed":
            out.append(f"richman_P={self.richman_P}")
        if self.L_floor is not None:
            out.append(f"L_floor={self.L_floor}")
        if self.top != "printed":
            out.append(f"top={self.top}" + (" (hypothesis)" if top_closures.TOP_CLOSURES[self.top].hypothesis else ""))
        if self.top_scale != 1.0:
            out.append(f"top_scale={self.top_scale}")
        if self.top_shear_scale != 1.0:
            out.append(f"top_shear_scale={self.top_shear_scale}")
        out.append(f"base={self.base}")
        if self.calibrated:
            out.append(f"calibrated(k_p={self.k_p:.4g}, k_s={self.k_s:.4g}, k_gamma={self.k_gamma:.4g}, "
                       f"k_q={self.k_q:.4g}" + (f"; {self.calibration}" if self.calibration else "") + ")")
        return out

    @property
    def calibrated(self) -> bool:
        """Whether any law carries a calibration factor other than 1."""
        return (self.k_p, self.k_s, self.k_gamma, self.k_q) != (1.0, 1.0, 1.0, 1.0)

    def with_(self, **changes: Any) -> "EKTModel":
        """A copy with fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("extra")
        return d

    # ---------------------------------------------------------------- closures used by every route
    def functions(self, nu):
        """f0…f5 and f1,ν at ``nu`` for this model, as a dict of arrays (with the calibration
        factors where the model has them)."""
        f = c.functions(nu, self.en, self.eps, self.nu_c, self.nu_f)
        if not self.calibrated:
            return f
        f = dict(f)
        for key, k in (("f1", self.k_p), ("f1_nu", self.k_p), ("f2", self.k_s), ("f3", self.k_gamma),
                       ("f4", self.k_q), ("f5", self.k_q)):
            f[key] = f[key] * k
        return f

    def f1(self, nu):
        """The pressure function of this model, k_p f1(ν) (eq. 21)."""
        return self.k_p * c.f1(nu, self.en, self.nu_c) if self.calibrated else c.f1(nu, self.en, self.nu_c)

    def f1_nu(self, nu):
        """d(k_p f1)/dν."""
        return self.k_p * c.f1_nu(nu, self.en, self.nu_c) if self.calibrated else c.f1_nu(nu, self.en, self.nu_c)

    def f2(self, nu):
        """The viscosity function of this model, k_s f2(ν) (eq. 22)."""
        return self.k_s * c.f2(nu, self.en, self.nu_c) if self.calibrated else c.f2(nu, self.en, self.nu_c)

    def f4(self, nu):
        """The conductivity function of this model, k_q f4(ν) (eq. 24)."""
        return self.k_q * c.f4(nu, self.en, self.nu_c) if self.calibrated else c.f4(nu, self.en, self.nu_c)

    def correlation_length(self, nu, du_dz, T, f0=None):
        """L (in d): f0 u′/T^½ (eq. 28) with EKT, 1 in classic KT; floored by ``L_floor`` if set.

        ``f0``: f0(ν) if the caller has it already (from `functions`), else computed here.
        """
        import numpy as np

        if not self.correlation:
            L = np.ones_like(np.asarray(T, dtype=float))
        else:
            if f0 is None:
                f0 = c.f0(nu, self.en, self.eps, self.nu_c, self.nu_f)
            L = f0 * np.abs(du_dz) / np.sqrt(T)
        if self.L_floor is not None:
            L = np.maximum(L, self.L_floor)
        return L
