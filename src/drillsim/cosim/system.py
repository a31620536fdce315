"""The co-simulated system: which FMU instances exist and which variables cross between them,
written as an SSP 1.0 system structure (SystemStructure.ssd) — the one source of truth for the
connections, read back by the coordinator and by other tools.

SSP 1.0 carries no communication step: the SSD states it in the annotations the engines read,
OMSimulator's (org.openmodelica: oms:FixedStepMaster on the system) and libcosim's
(com.opensimulationplatform: osp:FixedStepAlgorithm on the DefaultExperiment). A standalone SSD
(the .ssp for other tools) also binds the run without a String — `scenario_number` and the
scenario's values as Real parameters — since OMSimulator passes no String start values."""

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from drillsim.cosim.subsystems import SYSTEM_BINDINGS, SYSTEM_COMPONENTS, UNITS, system_components

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"

# instance name → FMU model identifier, from the subsystem declarations
COMPONENTS = dict(SYSTEM_COMPONENTS)


def connections_by_port_name(units):
    """The system's connections, matched by port name: every input of a unit that another unit
    of the system outputs under the same name (the declarations use one name for one crossing
    value on both ends, docs/fmus.md). An input two units output is taken from the unit its own
    declaration names (the unit class's INPUT_SOURCES), else refused; inputs no unit outputs
    (the surface controls and the rock, set from the scenario's schedules or by the master) stay
    unconnected. units: {instance: Unit class}, in the system's order."""
    sources = {}
    for inst, unit in units.items():
        for v in unit.VARIABLES:
            if v.causality == "output":
                sources.setdefault(v.name, []).append(inst)
    connections = []
    for inst, unit in units.items():
        chosen = getattr(unit, "INPUT_SOURCES", {})
        for v in unit.VARIABLES:
            if v.causality != "input":
                continue
            src = [a for a in sources.get(v.name, ()) if a != inst]
            if len(src) > 1 and v.name in chosen:
                src = [a for a in src if units[a].__name__ == chosen[v.name]]
            if len(src) > 1:
                raise ValueError(f"{inst}.{v.name}: output by {' and '.join(src)}; a port name must have one source")
            if src:
                connections.append((src[0], v.name, inst, v.name))
    return tuple(connections)


def system_connections(system="DrillingSystem"):
    """The connections of one of the SSP systems (drillsim.cosim.subsystems.SYSTEMS)."""
    return connections_by_port_name({inst: UNITS[model] for inst, model in system_components(system).items()})


# Every crossing value twice (docs/cosimulation.md, "stage-exact coupling"): as named, the
# string's waves at the end of the step and the partners' answers of their corrector stage;
# with the suffix, the string's waves at its predicted state U¹ (`_predicted`) and the
# partners' answers of their predictor stage (`_predictor`) — both declared by the units.
CONNECTIONS = system_connections()


def standalone_values(scenario):
    """The bindings that select `scenario` without a String: its number (a shipped scenario) and
    its value of every Real scenario parameter; and predict_lagged_inputs, since the engines
    that read a standalone SSD wire outputs to inputs once per step."""
    from drillsim.cosim.units import SCENARIO_NUMBERS, SCENARIO_PARAMETERS, Unit
    from drillsim.scenario import load_scenario

    sc = load_scenario(scenario)
    reader = Unit.__new__(Unit)  # only its reader of dotted names
    reader.scenario = sc
    values = {"scenario_number": SCENARIO_NUMBERS.index(scenario) + 1} if scenario in SCENARIO_NUMBERS else {}
    values["predict_lagged_inputs"] = True
    values.update({v.name: float(reader._scenario_value(v.name)) for v in SCENARIO_PARAMETERS if v.kind == "real"})
    return values


def solver_step(scenario, parameters=None):
    """The solver's time step Δt for a scenario (what every FMU reports as `solver_step`)."""
    from drillsim.scenario import load_scenario
    from drillsim.solver.model import build_model

    overrides = [f"{k.replace('[', '.').replace(']', '')}={v!r}" for k, v in (parameters or {}).items()
                 if isinstance(v, float)]
    return build_model(load_scenario(scenario, overrides=overrides)).dt


def _step_annotations(system, experiment, step):
    """The communication step where OMSimulator and libcosim read it."""
    ann = ET.SubElement(ET.SubElement(system, f"{{{SSD_NS}}}Annotations"), f"{{{SSC_NS}}}Annotation",
                        {"type": "org.openmodelica"})
    info = ET.SubElement(ET.SubElement(ann, f"{{{OMS_NS}}}Annotations"), f"{{{OMS_NS}}}SimulationInformation")
    ET.SubElement(info, f"{{{OMS_NS}}}FixedStepMaster", {"description": "oms-ma", "stepSize": repr(step)})
    ann = ET.SubElement(ET.SubElement(experiment, f"{{{SSD_NS}}}Annotations"), f"{{{SSC_NS}}}Annotation",
                        {"type": "com.opensimulationplatform"})
    ET.SubElement(ET.SubElement(ann, f"{{{OSP_NS}}}Algorithm"), f"{{{OSP_NS}}}FixedStepAlgorithm",
                  {"baseStepSize": repr(step)})


def write_ssd(path, *, system="DrillingSystem", scenario="paper", fmu_folder="resources", parameters=None, step=None,
              standalone=False):
    """Write SystemStructure.ssd of `system` (drillsim.cosim.subsystems.SYSTEMS): its subsystem
    FMUs, their connections, the scenario parameters bound alike on every component, and the
    communication step (default: the solver step) in OMSimulator's and libcosim's annotations,
    and the system's own bindings on single instances (subsystems.SYSTEM_BINDINGS).
    `standalone` also binds the scenario without a String (standalone_values) for engines that
    pass none; the coordinator, which sets the scenario by name, reads the plain one."""
    components = system_components(system)
    connections = system_connections(system)
    ET.register_namespace("ssd", SSD_NS)
    ET.register_namespace("ssc", SSC_NS)
    ET.register_namespace("ssv", SSV_NS)
    ET.register_namespace("oms", OMS_NS)
    ET.register_namespace("osp", OSP_NS)
    root = ET.Element(f"{{{SSD_NS}}}SystemStructureDescription", {"version": "1.0", "name": system})
    node = ET.SubElement(root, f"{{{SSD_NS}}}System", {"name": system})
    elements = ET.SubElement(node, f"{{{SSD_NS}}}Elements")
    values = {"scenario": scenario, **(standalone_values(scenario) if standalone else {}), **(parameters or {})}
    for instance, model in components.items():
        comp = ET.SubElement(elements, f"{{{SSD_NS}}}Component", {
            "name": instance, "type": "application/x-fmu-sharedlibrary",
            "source": f"{fmu_folder}/{model}.fmu"})
        connectors = ET.SubElement(comp, f"{{{SSD_NS}}}Connectors")
        names = {(c[1], "output") for c in connections if c[0] == instance}
        names |= {(c[3], "input") for c in connections if c[2] == instance}
        for name, kind in sorted(names):
            con = ET.SubElement(connectors, f"{{{SSD_NS}}}Connector", {"name": name, "kind": kind})
            ET.SubElement(con, f"{{{SSC_NS}}}Real")
        bindings = ET.SubElement(comp, f"{{{SSD_NS}}}ParameterBindings")
        binding = ET.SubElement(bindings, f"{{{SSD_NS}}}ParameterBinding")
        pvalues = ET.SubElement(binding, f"{{{SSD_NS}}}ParameterValues")
        pset = ET.SubElement(pvalues, f"{{{SSV_NS}}}ParameterSet", {"version": "1.0", "name": "scenario"})
        params = ET.SubElement(pset, f"{{{SSV_NS}}}Parameters")
        for name, value in {**values, **SYSTEM_BINDINGS.get(system, {}).get(instance, {})}.items():
            p = ET.SubElement(params, f"{{{SSV_NS}}}Parameter", {"name": name})
            if isinstance(value, str):
                ET.SubElement(p, f"{{{SSV_NS}}}String", {"value": value})
            elif isinstance(value, bool):
                ET.SubElement(p, f"{{{SSV_NS}}}Boolean", {"value": str(value).lower()})
            elif isinstance(value, int):
                ET.SubElement(p, f"{{{SSV_NS}}}Integer", {"value": str(value)})
            else:
                ET.SubElement(p, f"{{{SSV_NS}}}Real", {"value": repr(float(value))})
    wires = ET.SubElement(node, f"{{{SSD_NS}}}Connections")
    for a, av, b, bv in connections:
        ET.SubElement(wires, f"{{{SSD_NS}}}Connection", {
            "startElement": a, "startConnector": av, "endElement": b, "endConnector": bv})
    experiment = ET.SubElement(root, f"{{{SSD_NS}}}DefaultExperiment", {"startTime": "0.0", "stopTime": "60.0"})
    _step_annotations(node, experiment, solver_step(scenario, parameters) if step is None else float(step))
    ET.indent(root)
    Path(path).write_bytes(ET.tostring(root, encoding="UTF-8", xml_declaration=True))
    return Path(path)


def write_ssp(path, models_dir, ssd_path, system="DrillingSystem"):
    """An .ssp archive: SystemStructure.ssd with the system's FMUs under resources/."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(ssd_path, "SystemStructure.ssd")
        for model in system_components(system).values():
            z.write(Path(models_dir) / f"{model}.fmu", f"resources/{model}.fmu")
    return Path(path)


def read_ssd(path):
    """(components {instance: fmu source}, connections [(a, av, b, bv)], parameters {instance:
    {name: value}}) from an SSD file (drillsim.cosim.ssp reads it)."""
    from drillsim.cosim.ssp import read_system

    desc = read_system(path, require_fmus=False)
    try:
        return ({name: c.source for name, c in desc.components.items()}, list(desc.connections),
                {name: dict(c.parameters) for name, c in desc.components.items()})
    finally:
        desc.close()
