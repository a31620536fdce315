"""The subsystems delivered as FMUs, declared once. Each declaration names the FMU (its model
identifier), the co-simulation unit it wraps (whose variable tables are its ports, parameters
and outputs, drillsim.cosim.units), its instance name in the co-simulated SSP systems (None for
an FMU outside them), the systems it is a component of, and a one-line summary. Read by build_fmu.py (what to build, the FMU's
pythonfmu script, the variable tables of docs/fmus.md), by the SSP system (its components; the
connections follow by port name, drillsim.cosim.system) and by the tests."""

from dataclasses import dataclass

from drillsim.cosim.control_units import AutodrillerUnit
from drillsim.cosim.units import (
    BitUnit, DrawworksUnit, DrillingSystemUnit, PdmUnit, StringHydraulicsUnit, TopDriveUnit, Unit,
)

#: The co-simulated SSP systems: the four drilling subsystems, and those with surface control
#: (the autodriller on the drawworks, the top drive at the string's top torsion port).
SYSTEMS = ("DrillingSystem", "DrillingSystemControlled")

#: Parameters a system binds on one of its instances beside the scenario's (bound on all): the
#: string of a system with a TopDrive takes its top speed from it.
SYSTEM_BINDINGS = {"DrillingSystemControlled": {"string": {"top_drive_partner": True}}}


@dataclass(frozen=True)
class Subsystem:
    model: str             # the FMU's model identifier (and its slave class name)
    unit: type             # the co-simulation unit the slave wraps
    instance: str | None   # its instance name in the co-simulated systems; None: in none
    summary: str           # what the FMU is, in one line
    systems: tuple = SYSTEMS   # the SSP systems it is a component of (with an instance name)
    role: str | None = None    # its role in the drilling policy (drillsim.cosim.coordinator); None: none

    def __post_init__(self):
        if not (isinstance(self.unit, type) and issubclass(self.unit, Unit)):
            raise TypeError(f"{self.model}: unit {self.unit!r} is not a drillsim.cosim.units.Unit")
        if not self.model.isidentifier():
            raise ValueError(f"{self.model!r}: a model identifier must be a Python identifier")
        for name in self.unit.RESULTS:
            causality = self.unit.variable(name).causality   # an unknown name: UnitError naming it
            if causality not in ("output", "input"):
                raise ValueError(f"{self.model}: results column source {name} is a {causality}, "
                                 "not an output or input")
        unknown = set(self.systems) - set(SYSTEMS)
        if unknown:
            raise ValueError(f"{self.model}: unknown system(s) {', '.join(sorted(unknown))}: the systems are "
                             f"{', '.join(SYSTEMS)}")


# in the co-simulated system's order (its SSD lists the components so)
SUBSYSTEMS = (
    Subsystem("StringHydraulics", StringHydraulicsUnit, "string",
              "Drill string and mud in pipe and annulus: the PDE part", role="string"),
    Subsystem("Drawworks", DrawworksUnit, "drawworks", "Drawworks: drum and brake", role="drawworks"),
    Subsystem("Pdm", PdmUnit, "pdm", "Positive displacement motor: rotor, characteristic, pressure drop",
              role="pdm"),
    Subsystem("Bit", BitUnit, "bit", "PDC bit: bit-rock interaction, hole depth, nozzle loss", role="bit"),
    Subsystem("Autodriller", AutodrillerUnit, "autodriller",
              "Autodriller: a digital PI on the drawworks control torque", systems=("DrillingSystemControlled",)),
    Subsystem("TopDrive", TopDriveUnit, "top_drive",
              "Top drive: PI speed loop (plain or impedance-matched) at the string's top",
              systems=("DrillingSystemControlled",), role="top_drive"),
    Subsystem("DrillingSystem", DrillingSystemUnit, None, "The whole drilling system, monolithic", systems=()),
)

UNITS = {s.model: s.unit for s in SUBSYSTEMS}
FMU_NAMES = tuple(s.model for s in SUBSYSTEMS)

#: A drilling subsystem's role in the drilling policy, by the FMU's model identifier.
ROLES = {s.model: s.role for s in SUBSYSTEMS if s.role is not None}
#: The roles of the drilling system (the components of "DrillingSystem"); the others are optional.
REQUIRED_ROLES = tuple(s.role for s in SUBSYSTEMS if s.role is not None and "DrillingSystem" in s.systems)


def result_sources(roles):
    """(outputs, inputs): where each results column of a system with these roles is read, as
    {column: (role, variable, scale to drilling units)}, from the units' RESULTS declarations.
    A column several units declare is read from an optional role's output before a required
    role's, and from any output before an input (no output carries it): with a TopDrive its
    speed and motor torque, else the string's rotary_speed input and its surface torque."""
    best = {}
    for s in SUBSYSTEMS:
        if s.role is None or s.role not in roles:
            continue
        for name, columns in s.unit.RESULTS.items():
            is_input = s.unit.variable(name).causality == "input"
            rank = (is_input, s.role in REQUIRED_ROLES)
            for column, scale in columns:
                if column not in best or rank < best[column][0]:
                    best[column] = (rank, (s.role, name, scale))
    outputs = {c: src for c, (rank, src) in best.items() if not rank[0]}
    inputs = {c: src for c, (rank, src) in best.items() if rank[0]}
    return outputs, inputs


def system_components(system="DrillingSystem"):
    """{instance: model identifier} of an SSP system's components, in the declarations' order."""
    if system not in SYSTEMS:
        raise KeyError(f"no system {system!r}: the systems are {', '.join(SYSTEMS)}")
    return {s.instance: s.model for s in SUBSYSTEMS if s.instance is not None and system in s.systems}


SYSTEM_COMPONENTS = system_components()


def subsystem(model):
    """The declaration of a model identifier; an unknown one is refused naming the known."""
    for s in SUBSYSTEMS:
        if s.model == model:
            return s
    raise KeyError(f"no subsystem {model!r}: the subsystems are {', '.join(FMU_NAMES)}")


def element_subsystem(element):
    """The subsystem of the drilling system with a port element (drillsim.port_elements): its FMU
    is built from the element's declaration alone (build_fmu.build_element)."""
    from drillsim.cosim.element_units import element_system_unit
    return Subsystem(element.model, element_system_unit(element), None,
                     f"The whole drilling system, monolithic, with {element.summary_phrase}",
                     systems=())


def fmu_script(sub):
    """The pythonfmu script of a subsystem's FMU: its slave class is the unit behind
    drillsim.cosim.slave.unit_slave, after the loader has made the packed solver importable. A
    port element's unit is made in the FMU from its declaration (packed beside the script)."""
    element = getattr(sub.unit, "ELEMENT", None)
    if element is None:
        source, unit = f"{sub.unit.__module__}.{sub.unit.__name__}", sub.unit.__name__
        imports = f"from {sub.unit.__module__} import {unit}  # noqa: E402\n"
    else:
        module, name = element.reference()
        source, unit = f"{module}.{name} and drillsim.cosim.element_units", f"element_system_unit({name})"
        imports = ("from drillsim.cosim.element_units import element_system_unit  # noqa: E402\n"
                   f"from {module} import {name}  # noqa: E402\n")
    return (f'"""{sub.model} FMU — {sub.summary}. No physics here: {source}."""\n'
            "\n"
            "from pythonfmu import Fmi2Slave\n"
            "\n"
            "import drillsim_fmu_loader  # the packed solver, from a stable path\n"
            "drillsim_fmu_loader.keep_alive(globals())\n"
            "\n"
            "from drillsim.cosim.slave import unit_slave  # noqa: E402\n"
            + imports +
            "\n"
            "\n"
            f"@unit_slave({unit})\n"
            f"class {sub.model}(Fmi2Slave):\n"
            "    pass\n")
