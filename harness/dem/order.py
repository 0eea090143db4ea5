"""Layering order of a DEM chute flow: has the flow crystallized into sliding layers?

Units d = ρ_p = g = 1; z is measured from the floor's top (the glued spheres' tops sit at z = 1).

Extended kinetic theory describes a *disordered* flow. Identical spheres in a small periodic
cell can instead organize into flat layers that slide over each other: the flow then dissipates
less, accelerates, and its profiles are no longer those EKT is about. The layering shows in the
heights of the sphere centres alone. The order parameter is the largest one-dimensional
structure factor amplitude of the centres' heights in the core,

    ψ_z = max_a | ⟨exp(2πi z_j / a)⟩_j |,   a ∈ [A_MIN, A_MAX],

over the spheres between ``CORE_OFFSET`` above the base tops and ``CORE_OFFSET`` below the
free surface (its 99th height percentile), where layering next to a wall is expected in any
flow. ψ_z is 1 for centres on planes a apart, ~(π / 4N)^½ for N uncorrelated heights (0.02
for the ~2400 core spheres of a paper-level scene), and small for a dense disordered flow.
`ORDERED_PSI` separates the two; `ordered_since` says from when a run's series stayed above it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: Range of layer spacings searched (d). Close-packed planes are 0.816 d apart, square layers
#: 1 d; sheared layers sit in between (0.87–0.91 d measured in the ordered LAMMPS state).
A_MIN, A_MAX, N_A = 0.75, 1.15, 161
#: Distance (d) kept from the base tops and from the free surface (wall-induced layering decays
#: within ~3 d in a disordered flow).
CORE_OFFSET = 3.0
#: ψ_z at and above which the core is called layered. Measured (LAMMPS, e_n 0.7, θ 26°, core
#: 4 ≤ z ≤ h₉₉ − 3): disordered steady flows give 0.057–0.204 over the 250 paper-level averaging
#: snapshots (0.044–0.152 standard level, 0.056–0.292 quick; e_n 0.6, 26°, paper: 0.047–0.181);
#: a flow that has crystallized sits at 0.77–0.91 (e_n 0.7, 24°, paper level, long after the
#: transition). 0.5 lies between the two; during a transition ψ_z climbs through it within
#: ~50 (d/g)^½ (0.21–0.34 before, e.g. 0.51 and 0.66 at the first two checks above it).
ORDERED_PSI = 0.5
#: A run is ordered when every check over at least ``ORDERED_SPAN`` of simulated time
#: ((d/g)^½), and at least ``ORDERED_CHECKS`` checks, is at or above `ORDERED_PSI`: one high
#: value may be a fluctuation; a layered core that persists over 30 (d/g)^½ (three paper-level
#: segments, two at the standard and quick levels' 20) is not. The stop cannot be undone.
ORDERED_CHECKS = 2
ORDERED_SPAN = 30.0
#: Fewer core spheres than this: no verdict (the structure factor of a handful of heights is noise).
MIN_CORE = 50


@dataclass(frozen=True)
class Layering:
    """ψ_z of one configuration, the spacing a that maximizes it, and the core it was taken over."""

    psi: float
    spacing: float
    n_core: int
    z_lo: float
    z_hi: float

    @property
    def ordered(self) -> bool:
        return self.n_core >= MIN_CORE and self.psi >= ORDERED_PSI

    def to_dict(self) -> dict:
        return dict(asdict(self), ordered=self.ordered)


def base_top(n_base: int) -> float:
    """Height of the base's tops above the floor (d): the glued spheres' tops, or the floor."""
    return 1.0 if n_base else 0.0


def layering(z, base_top: float = 1.0) -> Layering:
    """ψ_z (module docstring) of the flowing spheres' centre heights ``z`` (any shape, d).

    Raises ValueError for non-finite heights (a configuration that is not a state)."""
    z = np.asarray(z, dtype=float).ravel()
    if z.size and not np.all(np.isfinite(z)):
        raise ValueError("z: non-finite sphere heights")
    if z.size == 0:
        return Layering(0.0, float("nan"), 0, float("nan"), float("nan"))
    z_lo = base_top + CORE_OFFSET
    z_hi = float(np.percentile(z, 99)) - CORE_OFFSET
    core = z[(z >= z_lo) & (z <= z_hi)]
    if core.size < MIN_CORE:
        return Layering(0.0, float("nan"), int(core.size), z_lo, z_hi)
    a = np.linspace(A_MIN, A_MAX, N_A)
    amp = np.abs(np.exp(2j * np.pi * core[None, :] / a[:, None]).mean(axis=1))
    i = int(np.argmax(amp))
    return Layering(float(amp[i]), float(a[i]), int(core.size), z_lo, z_hi)


def ordered_since(series: list[dict], span: float = ORDERED_SPAN, checks: int = ORDERED_CHECKS) -> float | None:
    """Time from which the trailing entries of ``series`` (dicts with ``t`` and ``ordered``,
    oldest first) are all ordered, if they are at least ``checks`` and cover at least ``span``
    of time; None if the run is not (yet) ordered."""
    run = 0
    for rec in reversed(series):
        if not rec.get("ordered"):
            break
        run += 1
    if run < checks:
        return None
    t0 = float(series[len(series) - run]["t"])
    return t0 if float(series[-1]["t"]) - t0 >= span - 1e-9 else None


def intermittency(series: list[dict], since: float | None = None) -> dict:
    """Ordered and disordered episodes of a layering series (dicts with ``t`` and ``ordered``,
    oldest first), from ``since`` on (default: the first check): the fraction of the watched time
    spent ordered, the durations of the ordered and of the disordered episodes ((d/g)^½; a
    check's state holds until the next check, the last one's until the series ends), and whether
    the flow melted again (a disordered check after an ordered one). The test of the paper's
    intermittent layering (Sec. 4.2) on a run that continues past its first ordering.

    >>> s = [{"t": t, "ordered": o} for t, o in [(0, False), (10, True), (20, True), (30, False), (40, True), (50, True)]]
    >>> r = intermittency(s)
    >>> r["fraction_ordered"], r["ordered_episodes"], r["disordered_episodes"], r["melted_again"]
    (0.6, [20.0, 10.0], [10.0, 10.0], True)
    """
    pts = [(float(r["t"]), bool(r.get("ordered"))) for r in series if since is None or float(r["t"]) >= since - 1e-9]
    out = {"t_from": pts[0][0] if pts else None, "t_to": pts[-1][0] if pts else None, "n_checks": len(pts),
           "fraction_ordered": None, "ordered_episodes": [], "disordered_episodes": [], "melted_again": False}
    if len(pts) < 2:
        return out
    eps: list[list] = []  # [state, t_start, t_end]
    for (t, o), (t_next, _) in zip(pts, pts[1:] + [(pts[-1][0], None)]):
        if eps and eps[-1][0] == o:
            eps[-1][2] = t_next
        else:
            eps.append([o, t, t_next])
    eps[-1][2] = max(eps[-1][2], pts[-1][0])
    span = pts[-1][0] - pts[0][0]
    ordered = sum(e[2] - e[1] for e in eps if e[0])
    out.update(fraction_ordered=ordered / span if span > 0 else None,
               ordered_episodes=[e[2] - e[1] for e in eps if e[0]],
               disordered_episodes=[e[2] - e[1] for e in eps if not e[0]],
               melted_again=any(a[0] and not b[0] for a, b in zip(eps, eps[1:])))
    return out
