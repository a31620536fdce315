"""Bit FMU — PDC bit: bit-rock interaction, hole depth, nozzle loss. No physics here: drillsim.cosim.units.BitUnit."""

from pythonfmu import Fmi2Slave

import drillsim_fmu_loader  # the packed solver, from a stable path
drillsim_fmu_loader.keep_alive(globals())

from drillsim.cosim.slave import unit_slave  # noqa: E402
from drillsim.cosim.units import BitUnit  # noqa: E402


@unit_slave(BitUnit)
class Bit(Fmi2Slave):
    pass
