"""Co-simulation: the FMU units, their slaves, the SSP system and the coordinator.

The coordinator's choices live here so that the command line can offer them without importing
fmpy (drillsim.cosim.coordinator documents what each does)."""

ALGORITHMS = ("gauss-seidel", "iterative", "jacobi")
EXTRAPOLATIONS = ("linear", "none")
