"""Port elements: a memoryless law placed between a string end and the port's law.

An element at the top torsion port is a torque T_x(ω) on the top's rotation besides the string's
(a drag in the swivel, a gearbox loss, a viscous coupling): the driver — the rotary table, the top
drive, a partner's law — balances T_s + T_x, where T_s = Z ω − C is the string's own surface
torque against its up-going characteristic (C = C_t, Z = Z_t). Linear in ω over a stage,
T_x ≈ T_0 + c ω, the element leaves the law a characteristic of the same form,

    T_s + T_x = Z' ω − C',    C' = C − T_0,   Z' = Z + c,

so the port's law runs unchanged against (C', Z') and the string's face still follows from its
own (C, Z). An element is one compiled function of that transform:

    element(C, Z, Δt, params, out):   out[0], out[1] = C', Z'

(`port_element` compiles a Python function to it, a numba cfunc of ELEMENT_SIGNATURE; every
element has the same signature, so the stepper is compiled once for all of them and stays in
numba's disk cache). Its torque at the speed the law returned is T_x = (C − C') + (Z' − Z) ω
(layout D_TOP_ELEMENT_TORQUE). `no_element` is the identity: a string without an element.
"""

import numpy as np
from numba import cfunc, types

from drillsim.jit import jit

#: element(C, Z, Δt, params, out): the characteristic (C', Z') the port's law sees, into out[0:2].
ELEMENT_SIGNATURE = types.void(types.float64, types.float64, types.float64, types.CPointer(types.float64),
                               types.CPointer(types.float64))


def port_element(law):
    """Compile `law(invariant, impedance, dt, params, out)` as a port element (a cfunc of
    ELEMENT_SIGNATURE, cached on disk beside its module). `params` and `out` are float64
    pointers: the element's parameter array and the two slots (C', Z') it must write."""
    return cfunc(ELEMENT_SIGNATURE, cache=True, error_model="numpy")(law)


@port_element
def no_element(invariant, impedance, dt, params, out):
    """The identity: the port's law sees the string's own characteristic."""
    out[0] = invariant
    out[1] = impedance


#: The parameters of a string without an element (an element's array is never empty).
NO_ELEMENT_PARAMS = np.zeros(1)


@jit
def element_transform(element, invariant, impedance, dt, params):
    """(C', Z'): the characteristic the port's law sees through `element`."""
    out = np.empty(2)
    element(invariant, impedance, dt, params.ctypes, out.ctypes)
    return out[0], out[1]


@jit
def element_torque(element, invariant, impedance, dt, params, speed):
    """T_x = (C − C') + (Z' − Z) ω: the element's torque at the top speed ω."""
    law_invariant, law_impedance = element_transform(element, invariant, impedance, dt, params)
    return (invariant - law_invariant) + (law_impedance - impedance) * speed
