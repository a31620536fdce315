"""Pdm FMU — Positive displacement motor: rotor, characteristic, pressure drop. No physics here: drillsim.cosim.units.PdmUnit."""

from pythonfmu import Fmi2Slave

import drillsim_fmu_loader  # the packed solver, from a stable path
drillsim_fmu_loader.keep_alive(globals())

from drillsim.cosim.slave import unit_slave  # noqa: E402
from drillsim.cosim.units import PdmUnit  # noqa: E402


@unit_slave(PdmUnit)
class Pdm(Fmi2Slave):
    pass
