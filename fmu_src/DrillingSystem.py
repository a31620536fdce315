"""DrillingSystem FMU — The whole drilling system, monolithic. No physics here: drillsim.cosim.units.DrillingSystemUnit."""

from pythonfmu import Fmi2Slave

import drillsim_fmu_loader  # the packed solver, from a stable path
drillsim_fmu_loader.keep_alive(globals())

from drillsim.cosim.slave import unit_slave  # noqa: E402
from drillsim.cosim.units import DrillingSystemUnit  # noqa: E402


@unit_slave(DrillingSystemUnit)
class DrillingSystem(Fmi2Slave):
    pass
