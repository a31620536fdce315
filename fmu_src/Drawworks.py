"""Drawworks FMU — Drawworks: drum and brake. No physics here: drillsim.cosim.units.DrawworksUnit."""

from pythonfmu import Fmi2Slave

import drillsim_fmu_loader  # the packed solver, from a stable path
drillsim_fmu_loader.keep_alive(globals())

from drillsim.cosim.slave import unit_slave  # noqa: E402
from drillsim.cosim.units import DrawworksUnit  # noqa: E402


@unit_slave(DrawworksUnit)
class Drawworks(Fmi2Slave):
    pass
