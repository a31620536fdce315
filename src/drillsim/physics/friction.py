"""Soft-string Coulomb friction (Johancsik et al. 1984; paper eqs. 15, 19).

    f_n = sqrt((w sin α − T_e α′)² + (T_e sin α ψ′)²)         contact force per length (N/m)
    f_c = k_t f_n u / |V|,   b = k_θ f_n (¼ ω D0²) / |V|,   |V| = sqrt(u² + (½ ω D0)²)

f_c is the axial force (N/m) and b the torque (N·m/m) per unit length, both opposing the
contact-point velocity. |V| is regularised by a small speed so that the ratio is smooth at rest.
"""

import math

from drillsim.jit import jit


@jit
def contact_force(buoyed_weight, effective_tension, inclination, dinc_ds, dazi_ds):
    """Normal contact force per unit length f_n (N/m), eq. 15."""
    return contact_force_from_sine(buoyed_weight, effective_tension, math.sin(inclination), dinc_ds,
                                   dazi_ds)


@jit
def contact_force_from_sine(buoyed_weight, effective_tension, sin_inclination, dinc_ds, dazi_ds):
    """contact_force with sin α given: the solver keeps it per cell (no call in its cell loop,
    which then vectorises)."""
    a = buoyed_weight * sin_inclination - effective_tension * dinc_ds
    b = effective_tension * sin_inclination * dazi_ds
    return math.sqrt(a * a + b * b)


@jit
def axial_friction(normal_force, friction_factor, axial_velocity, angular_velocity,
                   outer_diameter, regularisation_speed):
    """Axial Coulomb friction per length f_c (N/m), eq. 15: positive when u > 0 (opposes it)."""
    vt = 0.5 * angular_velocity * outer_diameter
    speed = math.sqrt(axial_velocity * axial_velocity + vt * vt
                      + regularisation_speed * regularisation_speed)
    return friction_factor * normal_force * axial_velocity / speed


@jit
def friction_torque(normal_force, friction_factor, axial_velocity, angular_velocity,
                    outer_diameter, regularisation_speed):
    """Coulomb friction torque per length b (N·m/m), eq. 19: same sign as ω (opposes it)."""
    vt = 0.5 * angular_velocity * outer_diameter
    speed = math.sqrt(axial_velocity * axial_velocity + vt * vt
                      + regularisation_speed * regularisation_speed)
    return friction_factor * normal_force * 0.5 * outer_diameter * vt / speed
