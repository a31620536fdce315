"""`--set` overrides as FMU parameter values: list indices in FMI's structured form, values read
as the scenario loader reads them (on every Python pyproject.toml allows)."""

from drillsim.compare import fmu_parameters


def test_overrides_become_fmu_parameters():
    got = fmu_parameters(["bit.wob_initial=40e3", "string.sections.1.length=120",
                          "numerics.limiter=minmod", "meta.name = 'x'", "surface.flag=true"])
    assert got == {"bit.wob_initial": 40e3, "string.sections[1].length": 120,
                   "numerics.limiter": "minmod", "meta.name": "x", "surface.flag": True}
    assert isinstance(got["bit.wob_initial"], float)
