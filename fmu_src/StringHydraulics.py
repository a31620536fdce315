"""StringHydraulics FMU — Drill string and mud in pipe and annulus: the PDE part. No physics here: drillsim.cosim.units.StringHydraulicsUnit."""

from pythonfmu import Fmi2Slave

import drillsim_fmu_loader  # the packed solver, from a stable path
drillsim_fmu_loader.keep_alive(globals())

from drillsim.cosim.slave import unit_slave  # noqa: E402
from drillsim.cosim.units import StringHydraulicsUnit  # noqa: E402


@unit_slave(StringHydraulicsUnit)
class StringHydraulics(Fmi2Slave):
    pass
