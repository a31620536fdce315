"""Elastic conduit areas under pressure (MODEL.md §2): Lamé thick-walled pipe and an elastic
borehole wall.

Hoop strain of the pipe wall at radius r (inner a, outer b), with the true axial stress
σ_z = T/A* = E ε − 2ν (P_o b² − P_i a²)/(b² − a²):

    ε_θ(r) = [σ_θ(r) − ν (σ_r(r) + σ_z)] / E
    σ_θ(a) = (P_i (a² + b²) − 2 P_o b²)/(b² − a²),  σ_r(a) = −P_i
    σ_θ(b) = (2 P_i a² − P_o (a² + b²))/(b² − a²),  σ_r(b) = −P_o

The borehole of radius R_h in an elastic medium of shear modulus G_w opens by u_r = P_o R_h/(2G_w).
Linearised, the bore area A_i and the annulus area A_o are affine in (P_i, P_o, ε):

    A_i = A_pi (1 + 2 ε_θ(a)),   A_o = A_h (1 + P_o/G_w) − A_po (1 + 2 ε_θ(b))

so each is stored as four coefficients per cell (constant term and the three slopes).
"""

import numpy as np

from drillsim.jit import jit


def area_coefficients(inner_diameter, outer_diameter, hole_diameter, wall_shear_modulus,
                      youngs_modulus, poisson_ratio, elastic=True):
    """Per-cell coefficients (bore: c0, cPi, cPo, cε; annulus: c0, cPi, cPo, cε) as a (8, n) array.

    With elastic=False the slopes are zero: the areas keep their unloaded values.
    """
    a2 = (0.5 * np.asarray(inner_diameter, dtype=float)) ** 2
    b2 = (0.5 * np.asarray(outer_diameter, dtype=float)) ** 2
    h2 = (0.5 * np.asarray(hole_diameter, dtype=float)) ** 2
    area_bore = np.pi * a2
    area_outer = np.pi * b2
    area_hole = np.pi * h2
    nu, e = poisson_ratio, youngs_modulus
    d = b2 - a2
    coeffs = np.zeros((8, a2.size))
    coeffs[0] = area_bore
    coeffs[4] = area_hole - area_outer
    if elastic:
        # ε_θ(a) = ai·P_i + ao·P_o − ν ε ;  ε_θ(b) = bi·P_i + bo·P_o − ν ε
        ai = ((a2 + b2) / d + nu - 2.0 * nu * nu * a2 / d) / e
        ao = (-2.0 * b2 / d + 2.0 * nu * nu * b2 / d) / e
        bi = (2.0 * a2 / d - 2.0 * nu * nu * a2 / d) / e
        bo = (-(a2 + b2) / d + nu + 2.0 * nu * nu * b2 / d) / e
        coeffs[1] = 2.0 * area_bore * ai
        coeffs[2] = 2.0 * area_bore * ao
        coeffs[3] = -2.0 * area_bore * nu
        coeffs[5] = -2.0 * area_outer * bi
        coeffs[6] = area_hole / np.asarray(wall_shear_modulus, dtype=float) - 2.0 * area_outer * bo
        coeffs[7] = 2.0 * area_outer * nu
    return coeffs


@jit
def conduit_area(c0, c_pi, c_po, c_eps, pressure_in, pressure_out, strain):
    """Affine area law A = c0 + c_Pi P_i + c_Po P_o + c_ε ε (m²)."""
    return c0 + c_pi * pressure_in + c_po * pressure_out + c_eps * strain


def effective_wave_speed(sound_speed, density, area, darea_dpressure):
    """Korteweg-type wave speed in a compliant conduit c_eff = c / sqrt(1 + ρ c² (dA/dP)/A)."""
    return sound_speed / np.sqrt(1.0 + density * sound_speed ** 2 * darea_dpressure / area)
