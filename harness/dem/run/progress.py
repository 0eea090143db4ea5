"""Progress lines of a running segment on stderr: phase, simulated time, steps/s, KE, h, u and
the wall-clock time left to the phase's time cap at the current rate.

Units d = ρ_p = g = 1 (times in (d/g)^½).
"""

from __future__ import annotations

import sys
import time


class Progress:
    """One line per progress report of the engine (``p``: t, sps, KE, h, u); the phase machine
    sets ``phase`` and ``t_cap`` before each segment."""

    def __init__(self, enabled: bool, label: str, dt: float):
        self.enabled = enabled
        self.label = label
        self.dt = dt
        self.phase = ""
        self.t_cap = None
        self.t_wall0 = time.monotonic()

    def __call__(self, p: dict) -> None:
        if not self.enabled:
            return
        eta = ""
        if self.t_cap is not None and p.get("sps", 0) > 0:
            rate = p["sps"] * self.dt  # simulated time per wall second
            eta = f"  ETA <= {max(0.0, self.t_cap - p['t']) / rate:.0f} s (phase cap)"
        print(f"[{self.label}] {self.phase:8s} t={p['t']:.2f} (d/g)^1/2  {p['sps']:.0f} steps/s  KE={p['KE']:.4g}"
              f"  h={p['h']:.2f}  u={p['u']:.3f}{eta}", file=sys.stderr, flush=True)
