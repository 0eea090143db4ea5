"""The table of top closures (eqs. 36–38 and their variants) and the check of DEM-measured top
values: which pressure-like quantity the top fixes, and to what constant (units d = ρ_p = g = 1).

Kept apart from `continuum.boundary`, which applies the closures, so that the model
(`continuum.model`, which validates its ``top`` against this table) and the boundary conditions
(which read the model) do not import each other. Depends on nothing but the standard library: a
closure's pressure function is the model's own f1 (eq. 21), passed in.

>>> sorted(TOP_CLOSURES)
['full_pressure', 'measured', 'mfp_ballistic', 'printed', 'printed_cos']
>>> TOP_CLOSURES["printed_cos"].constant(0.0), TOP_CLOSURES["printed"].pressure(0.25, 0.156, 9.9)
(0.039, 0.039)
>>> TOP_CLOSURES["full_pressure"].pressure(0.25, 0.5, 0.078)    # f1(ν_t) T_t, f1 passed in
0.039
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Literal

#: Keys of ``EKTModel.top_measured`` (the ``measured`` closure): the top height ``z_t`` (d) at
#: which the DEM values were read, the pressure ``p_t`` (or ``nu_t`` with ``T_t``, giving
#: p_t = f1(ν_t) T_t), and optionally ``s_t`` and ``Q_t`` (default p_t tan θ and −p_t T_t^½ tan²θ).
TOP_MEASURED_KEYS = ("z_t", "p_t", "nu_t", "T_t", "s_t", "Q_t")


@dataclass(frozen=True)
class TopClosure:
    """One closure of the top boundary: which quantity is fixed and to what constant.

    ``kind``: "nuT" (the quantity is ν_t T_t, the dilute-limit pressure) or "f1T" (the full EKT
    pressure f1(ν_t) T_t). ``hypothesis``: True for constants that are hypotheses, not the
    paper's printed values (the report labels them so). ``_constant(theta, nuT)`` gives c.
    """

    name: str
    kind: Literal["nuT", "f1T"]
    _constant: Callable[[float, float], float]
    hypothesis: bool
    description: str

    def pressure(self, nu_t: float, T_t: float, f1_t: float) -> float:
        """The quantity this closure fixes: ν_t T_t ("nuT") or f1(ν_t) T_t ("f1T")."""
        return nu_t * T_t if self.kind == "nuT" else f1_t * T_t

    def constant(self, theta: float, nuT: float = 0.039) -> float:
        """The constant c the quantity is fixed to, at inclination ``theta`` (radians).

        ``nuT`` is the printed value of eq. 36 (the model's ``top_nuT``), used by the closures
        that scale it; ``mfp_ballistic`` ignores it.
        """
        return float(self._constant(theta, nuT))

    @staticmethod
    def f1(model, nu_t: float) -> float:
        """f1(ν_t) of the model (eq. 21), the pressure function the "f1T" kind uses."""
        return float(model.f1(nu_t))


TOP_CLOSURES: dict[str, TopClosure] = {
    "printed": TopClosure("printed", "nuT", lambda th, k: k, False,
                          "nu_t T_t = 0.039, s_t = p_t tan(theta), Q_t = -p_t T_t^1/2 tan^2(theta) (eqs. 36-38)"),
    "full_pressure": TopClosure("full_pressure", "f1T", lambda th, k: k, False,
                                "full EKT pressure f1(nu_t) T_t = 0.039 at the top, s_t = p_t tan(theta)"),
    "printed_cos": TopClosure("printed_cos", "nuT", lambda th, k: k * math.cos(th), True,
                              "hypothesis: nu_t T_t = 0.039 cos(theta) (normal weight of the ballistic layer)"),
    "mfp_ballistic": TopClosure("mfp_ballistic", "nuT", lambda th, k: 1.0 / (6.0 * math.sqrt(2.0)), True,
                                "hypothesis: nu_t T_t = 1/(6 sqrt 2) ~ 0.118, where the mean free path "
                                "d/(6 sqrt2 nu) equals the ballistic height T/g"),
    "measured": TopClosure("measured", "f1T", lambda th, k: math.nan, False,
                           "top values p_t (or nu_t, T_t), s_t, Q_t read from a DEM profile at z_t"),
}




def check_top_measured(top_measured: dict | None, theta: float) -> None:
    """Validate ``EKTModel.top_measured`` for the ``measured`` closure (one-line ValueError)."""
    if not isinstance(top_measured, dict):
        raise ValueError("top='measured' needs top_measured, a dict with p_t (or nu_t and T_t), optional s_t, Q_t, z_t")
    unknown = set(top_measured) - set(TOP_MEASURED_KEYS)
    if unknown:
        raise ValueError(f"top_measured has unknown keys {sorted(unknown)}; allowed {list(TOP_MEASURED_KEYS)}")
    for k, v in top_measured.items():
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise ValueError(f"top_measured[{k!r}] must be a finite number; got {v!r}")
    if top_measured.get("p_t") is None and (top_measured.get("nu_t") is None or top_measured.get("T_t") is None):
        raise ValueError("top_measured needs p_t, or both nu_t and T_t")
    for k in ("p_t", "T_t", "s_t"):
        if top_measured.get(k) is not None and not top_measured[k] > 0:
            raise ValueError(f"top_measured[{k!r}] must be > 0; got {top_measured[k]!r}")
    nu_t = top_measured.get("nu_t")
    if nu_t is not None and not (0.0 < nu_t < 0.64):
        raise ValueError(f"top_measured['nu_t'] must satisfy 0 < nu_t < 0.64; got {nu_t!r}")
    # Q_t may have either sign: a measured flux is data (Q > 0 is upward, eq. 24; the DEM's top
    # flux points up, eq. 38's down) and the route decides whether a steady state exists.
