"""The co-simulated system: which FMU instances exist and which variables cross between them,
written as an SSP 1.0 system structure (SystemStructure.ssd) — the one source of truth for the
connections, read back by the coordinator and by other tools."""

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from drillsim.cosim.subsystems import SYSTEM_COMPONENTS, UNITS

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"

# instance name → FMU model identifier, from the subsystem declarations
COMPONENTS = dict(SYSTEM_COMPONENTS)


def connections_by_port_name(units):
    """The system's connections, matched by port name: every input of a unit that another unit
    of the system outputs under the same name (the declarations use one name for one crossing
    value on both ends, docs/fmus.md). An input two units output is refused; inputs no unit
    outputs (the surface controls and the rock, set from the scenario's schedules or by the
    master) stay unconnected. units: {instance: Unit class}, in the system's order."""
    sources = {}
    for inst, unit in units.items():
        for v in unit.VARIABLES:
            if v.causality == "output":
                sources.setdefault(v.name, []).append(inst)
    connections = []
    for inst, unit in units.items():
        for v in unit.VARIABLES:
            if v.causality != "input":
                continue
            src = [a for a in sources.get(v.name, ()) if a != inst]
            if len(src) > 1:
                raise ValueError(f"{inst}.{v.name}: output by {' and '.join(src)}; a port name must have one source")
            if src:
                connections.append((src[0], v.name, inst, v.name))
    return tuple(connections)


def _system_connections():
    return connections_by_port_name({inst: UNITS[model] for inst, model in COMPONENTS.items()})


# Every crossing value twice (docs/cosimulation.md, "stage-exact coupling"): as named, the
# string's waves at the end of the step and the partners' answers of their corrector stage;
# with the suffix, the string's waves at its predicted state U¹ (`_predicted`) and the
# partners' answers of their predictor stage (`_predictor`) — both declared by the units.
CONNECTIONS = _system_connections()


def write_ssd(path, *, scenario="paper", fmu_folder="resources", parameters=None):
    """Write SystemStructure.ssd: the four subsystem FMUs, their connections, and the scenario
    parameters bound alike on every component."""
    ET.register_namespace("ssd", SSD_NS)
    ET.register_namespace("ssc", SSC_NS)
    ET.register_namespace("ssv", SSV_NS)
    root = ET.Element(f"{{{SSD_NS}}}SystemStructureDescription", {"version": "1.0", "name": "DrillingSystem"})
    system = ET.SubElement(root, f"{{{SSD_NS}}}System", {"name": "DrillingSystem"})
    elements = ET.SubElement(system, f"{{{SSD_NS}}}Elements")
    values = {"scenario": scenario, **(parameters or {})}
    for instance, model in COMPONENTS.items():
        comp = ET.SubElement(elements, f"{{{SSD_NS}}}Component", {
            "name": instance, "type": "application/x-fmu-sharedlibrary",
            "source": f"{fmu_folder}/{model}.fmu"})
        connectors = ET.SubElement(comp, f"{{{SSD_NS}}}Connectors")
        names = {(c[1], "output") for c in CONNECTIONS if c[0] == instance}
        names |= {(c[3], "input") for c in CONNECTIONS if c[2] == instance}
        for name, kind in sorted(names):
            con = ET.SubElement(connectors, f"{{{SSD_NS}}}Connector", {"name": name, "kind": kind})
            ET.SubElement(con, f"{{{SSC_NS}}}Real")
        bindings = ET.SubElement(comp, f"{{{SSD_NS}}}ParameterBindings")
        binding = ET.SubElement(bindings, f"{{{SSD_NS}}}ParameterBinding")
        pvalues = ET.SubElement(binding, f"{{{SSD_NS}}}ParameterValues")
        pset = ET.SubElement(pvalues, f"{{{SSV_NS}}}ParameterSet", {"version": "1.0", "name": "scenario"})
        params = ET.SubElement(pset, f"{{{SSV_NS}}}Parameters")
        for name, value in values.items():
            p = ET.SubElement(params, f"{{{SSV_NS}}}Parameter", {"name": name})
            if isinstance(value, str):
                ET.SubElement(p, f"{{{SSV_NS}}}String", {"value": value})
            elif isinstance(value, bool):
                ET.SubElement(p, f"{{{SSV_NS}}}Boolean", {"value": str(value).lower()})
            else:
                ET.SubElement(p, f"{{{SSV_NS}}}Real", {"value": repr(float(value))})
    connections = ET.SubElement(system, f"{{{SSD_NS}}}Connections")
    for a, av, b, bv in CONNECTIONS:
        ET.SubElement(connections, f"{{{SSD_NS}}}Connection", {
            "startElement": a, "startConnector": av, "endElement": b, "endConnector": bv})
    ET.SubElement(root, f"{{{SSD_NS}}}DefaultExperiment", {"startTime": "0.0", "stopTime": "60.0"})
    ET.indent(root)
    Path(path).write_bytes(ET.tostring(root, encoding="UTF-8", xml_declaration=True))
    return Path(path)


def write_ssp(path, models_dir, ssd_path):
    """An .ssp archive: SystemStructure.ssd with the four FMUs under resources/."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(ssd_path, "SystemStructure.ssd")
        for model in COMPONENTS.values():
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
