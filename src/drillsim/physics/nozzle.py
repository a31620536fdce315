"""Bit-nozzle pressure drop, orifice equation (API RP 13D; Bourgoyne et al., Applied Drilling
Engineering, ch. 4), SI units: Q in m^3/s, rho in kg/m^3, A_n (total flow area) in m^2.

    dP_h = rho Q |Q| / (2 C_d^2 A_n^2)

The field form 156 rho Q^2 / (D_N1^2 + D_N2^2 + D_N3^2)^2 [psi, ppg, gpm, 1/32 in] is this
equation with C_d = 0.95.
"""

from drillsim.jit import jit


@jit
def nozzle_pressure_drop(flow_rate, density, nozzle_area, discharge_coefficient):
    """dP_h = rho Q |Q| / (2 C_d^2 A_n^2): nozzle pressure drop dP_h (Pa), signed like Q."""
    ca = discharge_coefficient * nozzle_area
    return density * flow_rate * abs(flow_rate) / (2.0 * ca * ca)


@jit
def nozzle_pressure_drop_dq(flow_rate, density, nozzle_area, discharge_coefficient):
    """d(dP_h)/dQ = rho |Q| / (C_d^2 A_n^2) (Pa s/m^3); zero at Q = 0."""
    ca = discharge_coefficient * nozzle_area
    return density * abs(flow_rate) / (ca * ca)
