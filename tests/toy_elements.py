"""A toy port element, added through its declaration alone (docs/architecture.md): a drag on the
string's top rotation, constant plus viscous, T_x = T_d + c ω. The tests run it monolithic and as
an FMU (test_port_element.py); nothing in drillsim names it."""

from drillsim.port_elements import PortElement, Var
from drillsim.solver.elements import port_element


@port_element
def top_drag(invariant, impedance, dt, params, out):
    """T_x = T_d + c ω (params: T_d, c): the law sees C' = C − T_d, Z' = Z + c."""
    out[0] = invariant - params[0]
    out[1] = impedance + params[1]


TOP_DRAG = PortElement(
    "TopDrag", "A drag on the top rotation: constant T_d plus viscous c ω", top_drag,
    parameters=(Var("drag", "parameter", "N.m", "Constant drag torque T_d", minimum=0.0),
                Var("damping", "parameter", "N.m.s", "Viscous drag coefficient c", minimum=0.0)),
    defaults=(2000.0, 0.0))
