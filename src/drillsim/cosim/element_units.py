"""The drilling system with a port element, as a co-simulation unit made from the element's
declaration (drillsim.port_elements): DrillingSystem's variables, the element's parameters as FMU
parameters (their defaults the start values) and its torque as one more output. The FMU's script
imports the declaration by name and calls `element_system_unit` on it (build_fmu.build_element)."""

from functools import lru_cache

from drillsim.cosim.units import DrillingSystemUnit, Var
from drillsim.monolithic import Simulation
from drillsim.solver import layout as L

#: The output every element system adds (the solver's D_TOP_ELEMENT_TORQUE).
ELEMENT_TORQUE = "top_element_torque"


@lru_cache(maxsize=None)
def element_system_unit(element):
    """The DrillingSystem unit with `element` (a PortElement) at the string's top rotation."""
    parameters = tuple(Var(f"{element.name}.{v.name}", "parameter", v.unit, v.description,
                           minimum=v.minimum, maximum=v.maximum) for v in element.parameters)

    def _simulation(self):
        values = {v.name: self.parameters[f"{element.name}.{v.name}"] for v in element.parameters}
        return Simulation(self.scenario, steady=self.steady, element=element.bind(**values))

    def _publish(self, row):
        DrillingSystemUnit._publish(self, row)
        self.values[ELEMENT_TORQUE] = float(L.split_row(row)[1][L.D_TOP_ELEMENT_TORQUE])

    return type(f"{element.name}SystemUnit", (DrillingSystemUnit,), {
        "__doc__": f"The whole monolithic system with {element.summary_phrase}.",
        "DESCRIPTION": DrillingSystemUnit.DESCRIPTION.rstrip(".") + f"; at the top rotation: {element.summary}.",
        "ELEMENT": element,
        "OWN_PARAMETERS": {**DrillingSystemUnit.OWN_PARAMETERS,
                           **{p.name: d for p, d in zip(parameters, element.defaults)}},
        "VARIABLES": (*parameters, *DrillingSystemUnit.VARIABLES,
                      Var(ELEMENT_TORQUE, "output", "N.m", element.torque_description)),
        "_simulation": _simulation,
        "_publish": _publish,
    })
