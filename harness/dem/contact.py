"""Linear spring–dashpot contact parameters of the paper (Sec. 2.1, eq. 2), for YADE's law.

Units d = ρ_p = g = 1, so a sphere has mass m = π/6 and stiffness is quoted in m g/d.

The paper's model is F_n = k_n δ − γ_n v_n, F_t = −k_t δ_t − γ_t v_t with k_t = 2/7 k_n,
γ_t = 2/7 γ_n, Coulomb μ; eq. 2 gives t_c and e_n of the *unclipped* oscillator with reduced
mass m_ij. YADE's ``Law2_ScGeom_ViscElPhys_Basic`` sets the normal force to zero when
k_n δ + γ_n v_n < 0 (no attraction), so the contact ends before δ = 0 and the restitution is
larger than eq. 2 says. We therefore choose γ_n by inverting the restitution of the *clipped*
oscillator (Schwager & Pöschel 2007; the same closed form YADE uses in ``get_en_from_cn``):

    e = exp(−β/ω · (π − arctan(2βω/(ω² − β²))))   for β < ω₀/√2,

with β = γ/(2 m_ij), ω₀² = k/m_ij, ω² = ω₀² − β², and the contact lasts
t_c = (π − arctan(2βω/(ω² − β²)))/ω. The two-sphere collision run in YADE
(``harness calibrate``) measures both and checks this mapping.

Base and wall convention (paper: "all these parameters are used as inputs for both
particle–particle and particle–flat wall collisions"): every contact uses the same pair k_n, γ_n,
k_t, γ_t. A glued base sphere or a wall does not move, so the reduced mass there is m, not m/2:
its restitution and contact time differ from the particle–particle ones (larger e, longer t_c);
`ContactParameters.base` gives the prediction and the collision test measures it.

>>> p = ContactParameters.from_restitution(en=0.5, kn_mgd=2e5, mu=0.45)
>>> round(restitution(p.kn, p.gn, MASS / 2), 6)
0.5
>>> round(p.gt / p.gn, 6), round(p.kt / p.kn, 6)
(0.285714, 0.285714)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from scipy.optimize import brentq

#: Mass of a sphere of unit diameter and density.
MASS = math.pi / 6.0
#: Ratios of tangential to normal stiffness and damping (paper, Sec. 2.1).
KT_OVER_KN = 2.0 / 7.0
GT_OVER_GN = 2.0 / 7.0
#: Time steps per contact time (paper: Δt = t_c / 50).
STEPS_PER_TC = 50


def _beta_omega(k: float, gamma: float, m_eff: float) -> tuple[float, float, float]:
    w0 = math.sqrt(k / m_eff)
    beta = gamma / (2.0 * m_eff)
    if beta >= w0 / math.sqrt(2.0):
        raise ValueError(
            f"damping ratio {beta / w0:.3f} >= 1/sqrt(2): outside the under-damped range the clipped "
            "restitution formula covers (e_n too small)"
        )
    return w0, beta, math.sqrt(w0 * w0 - beta * beta)


def restitution(k: float, gamma: float, m_eff: float, clipped: bool = True) -> float:
    """Normal restitution of one collision with reduced mass ``m_eff`` (clipped: YADE's law)."""
    w0, beta, w = _beta_omega(k, gamma, m_eff)
    if not clipped:
        return math.exp(-beta * math.pi / w)  # eq. 2
    return math.exp(-beta / w * (math.pi - math.atan2(2.0 * beta * w, w * w - beta * beta)))


def contact_time(k: float, gamma: float, m_eff: float, clipped: bool = True) -> float:
    """Duration of one collision (clipped: ends when the normal force reaches zero)."""
    w0, beta, w = _beta_omega(k, gamma, m_eff)
    if not clipped:
        return math.pi / w  # eq. 2
    return (math.pi - math.atan2(2.0 * beta * w, w * w - beta * beta)) / w


def gamma_for_restitution(en: float, k: float, m_eff: float, clipped: bool = True) -> float:
    """Pair damping γ_n giving restitution ``en`` for stiffness ``k`` and reduced mass ``m_eff``."""
    if not (0.0 < en <= 1.0):
        raise ValueError(f"en must satisfy 0 < en <= 1; got {en!r}")
    if en == 1.0:
        return 0.0
    lne = math.log(en)
    textbook = 2.0 * math.sqrt(k * m_eff) * (-lne) / math.sqrt(math.pi**2 + lne**2)
    if not clipped:
        return textbook
    gmax = 2.0 * math.sqrt(k * m_eff) / math.sqrt(2.0) * (1.0 - 1e-9)
    f = lambda g: restitution(k, g, m_eff, True) - en  # noqa: E731  (monotone decreasing in g)
    if f(gmax) > 0:
        raise ValueError(f"en={en} is below the smallest restitution of the clipped law ({en + f(gmax):.4f})")
    return brentq(f, 0.0, gmax, xtol=1e-14 * max(textbook, 1e-300), rtol=1e-13)


@dataclass(frozen=True)
class ContactParameters:
    """Pair parameters of every contact (force/length and force·time/length, units d = ρ_p = g = 1).

    ``kn`` = k_n, ``gn`` = γ_n, ``kt`` = 2/7 k_n, ``gt`` = 2/7 γ_n (zero when μ = 0), ``mu`` and
    ``mu_wall`` Coulomb coefficients, ``dt`` = t_c/50 with the particle–particle t_c of eq. 2.
    """

    en: float
    kn: float
    gn: float
    kt: float
    gt: float
    mu: float
    mu_wall: float
    dt: float
    calibration: str = "clipped"

    @classmethod
    def from_restitution(cls, en: float, kn_mgd: float, mu: float, mu_wall: float = 0.35,
                         clipped: bool = True) -> "ContactParameters":
        """Parameters for particle–particle restitution ``en`` and stiffness ``kn_mgd`` (m g/d)."""
        kn = kn_mgd * MASS
        gn = gamma_for_restitution(en, kn, MASS / 2.0, clipped)
        tc = contact_time(kn, gn, MASS / 2.0, clipped=False)
        tangential = mu > 0.0
        return cls(
            en=en, kn=kn, gn=gn,
            kt=KT_OVER_KN * kn if tangential else 0.0,
            gt=GT_OVER_GN * gn if tangential else 0.0,
            mu=mu, mu_wall=mu_wall, dt=tc / STEPS_PER_TC,
            calibration="clipped" if clipped else "textbook",
        )

    @property
    def textbook_factor(self) -> float:
        """γ_n used / γ_n of eq. 2 for the same e_n: the correction for YADE's tensile clipping."""
        return self.gn / gamma_for_restitution(self.en, self.kn, MASS / 2.0, clipped=False)

    def predicted(self) -> dict[str, float]:
        """Predicted restitution and contact time for particle–particle and particle–fixed contacts."""
        out = {}
        for name, m_eff in (("pp", MASS / 2.0), ("pb", MASS)):
            out[f"en_{name}"] = restitution(self.kn, self.gn, m_eff, True)
            out[f"tc_{name}"] = contact_time(self.kn, self.gn, m_eff, True)
        return out

    def to_dict(self) -> dict:
        d = asdict(self)
        d["textbook_factor"] = self.textbook_factor
        d.update(self.predicted())
        return d
