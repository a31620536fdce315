"""Port elements declared once: an element on the string's top rotation (a swivel drag, a gearbox
loss, a viscous coupling) from one `PortElement` declaration — its name, its law (a compiled
drillsim.solver.elements contract), its parameters with units and bounds — runs in the monolithic
solver (`Simulation(sc, element=DECLARATION.bind(...))`) and as an FMU of the drilling system with
it (drillsim.cosim.element_units, build_fmu.build_element); its torque is one more output, its
parameters FMU parameters, both from the declaration.

A declaration is a module-level name in an importable module (the FMU packs that module and
imports the declaration by name)."""

import sys
from dataclasses import dataclass

import numpy as np
from numba.core.ccallback import CFunc

from drillsim.cosim.units import Var  # noqa: F401  (a declaration's parameters: re-exported)


class ElementError(ValueError):
    """A port element's declaration or parameter values cannot be taken."""


@dataclass(frozen=True)
class BoundElement:
    """A declaration with its parameter values: what Simulation places at the top port."""
    name: str
    law: CFunc
    params: np.ndarray
    declaration: "PortElement"


@dataclass(frozen=True)
class PortElement:
    name: str            # an identifier: the FMU's model identifier is DrillingSystem<name>
    summary: str         # what the element is, in one line
    law: CFunc           # solver.elements.port_element(...): (C, Z, Δt, params, out) → C', Z'
    parameters: tuple    # Var(name, "parameter", unit, description, minimum=, maximum=), law order
    defaults: tuple      # one value per parameter
    torque_description: str = "Torque of the element on the top rotation T_x"

    def __post_init__(self):
        if not self.name.isidentifier():
            raise ElementError(f"port element {self.name!r}: a name must be a Python identifier")
        if not isinstance(self.law, CFunc):
            raise ElementError(f"port element {self.name}: its law must be compiled with "
                               "drillsim.solver.elements.port_element")
        if len(self.parameters) != len(self.defaults) or not self.parameters:
            raise ElementError(f"port element {self.name}: one default per parameter, at least one parameter")
        for v in self.parameters:
            if v.causality != "parameter" or v.kind != "real":
                raise ElementError(f"port element {self.name}: {v.name} must be a real parameter")
        self.bind()   # the defaults must be valid values

    @property
    def summary_phrase(self):
        """The summary inside a sentence (its first letter lowered)."""
        return self.summary[:1].lower() + self.summary[1:]

    @property
    def model(self):
        """The model identifier of the drilling-system FMU with this element."""
        return f"DrillingSystem{self.name}"

    def bind(self, **values):
        """The element with its parameters: the defaults, changed by `values` (by name). An
        unknown name, a non-finite value or one out of its bounds is refused, naming it."""
        names = [v.name for v in self.parameters]
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ElementError(f"port element {self.name}: no parameter {', '.join(unknown)} "
                               f"(its parameters: {', '.join(names)})")
        params = np.array([float(values.get(v.name, d)) for v, d in zip(self.parameters, self.defaults)])
        for v, x in zip(self.parameters, params):
            why = v.refusal(float(x))
            if why:
                raise ElementError(f"port element {self.name}: {why}")
        return BoundElement(self.name, self.law, params, self)

    def reference(self):
        """(module, name): where the declaration is importable from (for the FMU's script)."""
        module = self.law._pyfunc.__module__
        for name, value in vars(sys.modules[module]).items():
            if value is self:
                return module, name
        raise ElementError(f"port element {self.name}: its declaration is not a module-level name of {module}, "
                           "the module of its law")
