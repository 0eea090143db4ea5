"""ekt-harness: DEM (YADE) × EKT (BVP, FiPy, algebraic) validation of steady chute flows.

Dimensionless units throughout: d = ρ_p = g = 1.
"""

__version__ = "0.1.0"
