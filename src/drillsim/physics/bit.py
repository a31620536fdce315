"""PDC bit–rock interaction (paper eqs. 26–27; Detournay & Defourny 1992, Richard et al. 2002).

Depth of cut per revolution h = 2π u_R/Ω. With r_b the bit radius, e the intrinsic specific
energy, ζ the cutting-force ratio, κ the contact slope, l the total wear-flat width, μγ the
wear-flat friction times the bit constant:

    h <  l/κ :  G_b = r_b e h (ζ + κ),      B_c = ½ r_b² e h (1 + μγκ)
    h ≥ l/κ :  G_b = r_b e (ζ h + l),       B_c = ½ r_b² e (h + μγ l)

Both are continuous at h = l/κ; sharp cutters (l = 0) use the second line from h = 0.
Written as G_b = a1 h + a2 and B_c = b1 h + b2 per branch (the paper's a1, a2, b1, b2 of eq. 39).
"""

from drillsim.jit import jit


@jit
def cutting_coefficients(depth_of_cut, bit_radius, intrinsic_energy, cutting_ratio,
                         contact_slope, wear_flat_width, mu_gamma):
    """(a1, a2, b1, b2) of the branch that holds at depth of cut h (eq. 39)."""
    re = bit_radius * intrinsic_energy
    half_r2e = 0.5 * bit_radius * bit_radius * intrinsic_energy
    if depth_of_cut < wear_flat_width / contact_slope:
        return re * (cutting_ratio + contact_slope), 0.0, half_r2e * (1.0 + mu_gamma * contact_slope), 0.0
    return re * cutting_ratio, re * wear_flat_width, half_r2e, half_r2e * mu_gamma * wear_flat_width


@jit
def weight_on_bit(depth_of_cut, bit_radius, intrinsic_energy, cutting_ratio, contact_slope,
                  wear_flat_width, mu_gamma):
    """WOB G_b (N) at depth of cut h ≥ 0, eq. 27."""
    a1, a2, b1, b2 = cutting_coefficients(depth_of_cut, bit_radius, intrinsic_energy,
                                          cutting_ratio, contact_slope, wear_flat_width, mu_gamma)
    return a1 * depth_of_cut + a2


@jit
def torque_on_bit(depth_of_cut, bit_radius, intrinsic_energy, cutting_ratio, contact_slope,
                  wear_flat_width, mu_gamma):
    """TOB B_c (N·m) at depth of cut h ≥ 0, eq. 27."""
    a1, a2, b1, b2 = cutting_coefficients(depth_of_cut, bit_radius, intrinsic_energy,
                                          cutting_ratio, contact_slope, wear_flat_width, mu_gamma)
    return b1 * depth_of_cut + b2


@jit
def depth_of_cut_at_wob(wob, bit_radius, intrinsic_energy, cutting_ratio, contact_slope,
                        wear_flat_width, mu_gamma):
    """Invert eq. 27: the depth of cut h that a WOB G_b ≥ 0 produces (m)."""
    re = bit_radius * intrinsic_energy
    h_contact = wear_flat_width / contact_slope
    if wob < re * h_contact * (cutting_ratio + contact_slope):
        return wob / (re * (cutting_ratio + contact_slope))
    return (wob / re - wear_flat_width) / cutting_ratio


@jit
def depth_of_cut_against_string(char_axial, axial_impedance, bit_speed, bit_radius,
                                intrinsic_energy, cutting_ratio, contact_slope, wear_flat_width):
    """Depth of cut h when the bit law meets the string's incoming axial characteristic.

    At the bit the right-going characteristic gives T_e − Z u = C_a, and T_e(L) = −G_b, so
    G_b = −C_a − Z u with u = hΩ/2π. With G_b = a1 h + a2 on the branch that holds:
    h = (−C_a − a2) / (a1 + ZΩ/2π). Solved per branch in closed form; finite as Ω → 0.
    Returns 0 when the string does not press the bit (−C_a ≤ 0).
    """
    push = -char_axial
    if push <= 0.0:
        return 0.0
    re = bit_radius * intrinsic_energy
    zw = axial_impedance * bit_speed / (2.0 * 3.141592653589793)
    if zw < 0.0:
        zw = 0.0
    h_contact = wear_flat_width / contact_slope
    h = push / (re * (cutting_ratio + contact_slope) + zw)
    if h < h_contact:
        return h
    return (push - re * wear_flat_width) / (re * cutting_ratio + zw)


@jit
def rop_from_bit_speed(bit_speed, motor_torque, bit_radius, intrinsic_energy, cutting_ratio,
                       contact_slope, wear_flat_width, mu_gamma):
    """Steady ROP u_R = h Ω / 2π where the bit torque equals the motor torque (eqs. 38, 40)."""
    # B_c = b1 h + b2 on the branch; the branch boundary is at B_c(l/κ).
    half_r2e = 0.5 * bit_radius * bit_radius * intrinsic_energy
    h_contact = wear_flat_width / contact_slope
    if motor_torque < half_r2e * h_contact * (1.0 + mu_gamma * contact_slope):
        h = motor_torque / (half_r2e * (1.0 + mu_gamma * contact_slope))
    else:
        h = motor_torque / half_r2e - mu_gamma * wear_flat_width
    return h * bit_speed / (2.0 * 3.141592653589793)
