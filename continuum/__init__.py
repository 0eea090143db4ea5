"""Continuum routes of EKT for steady inclined chute flow (units d = ρ_p = g = 1).

Modules: `constitutive` (functions of Table 1 and eqs. 25–29), `model` (the effects a scene
calls for), `boundary` (eqs. 36–40), `algebraic` (eqs. 43–50), `result` (the common result
object), and the BVP and FiPy relaxation routes. `routes.solve` dispatches by name.
"""
