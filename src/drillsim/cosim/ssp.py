"""Reading an SSP 1.0 system: a SystemStructure.ssd, or an .ssp archive holding one with its
FMUs. What is read: the components (instance name, FMU file), their connectors, their parameter
bindings (inline or from an .ssv file; Real, Integer, Boolean, String, Enumeration values), the
connections, the default experiment and a communication step where the file gives one (the
annotations OMSimulator and libcosim read).

`check_connections` holds the connections against the FMUs' modelDescriptions: every end an
existing component and variable, an output (or calculated parameter) driving an input, the same
type and unit on both ends, one source per input. Every problem is reported, each naming both
ends."""

import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

from drillsim.cosim.fmi import CosimError

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS}

# annotation types whose attributes may carry a fixed communication step (s)
STEP_ANNOTATIONS = {
    "org.openmodelica": ("fixedStepSize", "stepSize"),
    "com.opensimulationplatform": ("baseStepSize", "stepSize"),
}


class SystemFileError(CosimError):
    """An SSD or .ssp that cannot be run as written; the message names the element at fault."""


@dataclass
class Component:
    name: str
    source: str                  # as written in the SSD
    fmu: Path                    # the file it resolves to
    connectors: dict = field(default_factory=dict)   # name → (kind, type or None)
    parameters: dict = field(default_factory=dict)   # name → value (float, int, bool or str)


@dataclass
class SystemDescription:
    name: str
    components: dict             # instance name → Component, in the SSD's order
    connections: list            # (start element, start connector, end element, end connector)
    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None
    archive_dir: Path | None = None   # where an .ssp was unpacked (removed by close())

    def close(self):
        if self.archive_dir is not None:
            shutil.rmtree(self.archive_dir, ignore_errors=True)
            self.archive_dir = None


def _value(element, where):
    """A typed SSV value element (ssv:Real, ssv:Integer, …) as a Python value."""
    tag = element.tag.split("}")[-1]
    raw = element.get("value")
    if raw is None:
        raise SystemFileError(f"{where}: a {tag} value without a value attribute")
    try:
        if tag == "Real":
            return float(raw)
        if tag in ("Integer", "Enumeration"):
            return int(raw)
    except ValueError:
        raise SystemFileError(f"{where}: {raw!r} is not a {tag} value") from None
    if tag == "Boolean":
        if raw not in ("true", "false", "1", "0"):
            raise SystemFileError(f"{where}: {raw!r} is not a Boolean value (true or false)")
        return raw in ("true", "1")
    if tag == "String":
        return raw
    raise SystemFileError(f"{where}: unsupported parameter type {tag}")


def _parameter_set(pset, where):
    values = {}
    for p in pset.iterfind(".//ssv:Parameter", NS):
        name = p.get("name")
        typed = [c for c in p if c.tag.startswith(f"{{{SSV_NS}}}")]
        if not name or not typed:
            raise SystemFileError(f"{where}: a parameter without a name or a typed value")
        values[name] = _value(typed[0], f"{where}: parameter {name}")
    return values


def _bindings(comp, root, where):
    values = {}
    for binding in comp.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        source = binding.get("source")
        if source:
            path = root / source
            if not path.is_file():
                raise SystemFileError(f"{where}: parameter values file {source} not found in {root}")
            values.update(_parameter_set(ET.parse(path).getroot(), f"{where} ({source})"))
        for pset in binding.iterfind("ssd:ParameterValues/ssv:ParameterSet", NS):
            values.update(_parameter_set(pset, where))
    return values


def _connectors(comp):
    out = {}
    for con in comp.iterfind("ssd:Connectors/ssd:Connector", NS):
        typed = [c.tag.split("}")[-1] for c in con if c.tag.startswith(f"{{{SSC_NS}}}")]
        out[con.get("name")] = (con.get("kind"), typed[0] if typed else None)
    return out


def _step_size(root, system):
    """A communication step from the engines' annotations, or None."""
    for node in (system, root):
        for ann in node.iterfind("ssd:Annotations/ssc:Annotation", NS) if node is not None else ():
            names = STEP_ANNOTATIONS.get(ann.get("type"))
            if not names:
                continue
            for child in ann.iter():
                for attr in names:
                    if child.get(attr) is not None:
                        try:
                            return float(child.get(attr))
                        except ValueError:
                            raise SystemFileError(f"annotation {ann.get('type')}: {attr} = "
                                                  f"{child.get(attr)!r} is not a number") from None
    return None


def _resolve(source, root):
    """The FMU file a component's source names: relative to the SSD's folder, else by file name
    beside it (an SSD copied out of its archive)."""
    path = Path(source)
    if not path.is_absolute():
        path = root / source
    if not path.is_file() and (root / Path(source).name).is_file():
        path = root / Path(source).name
    return path


def _read_ssd(path, archive_dir=None, require_fmus=True):
    root_dir = path.parent
    try:
        tree = ET.parse(path)
    except (ET.ParseError, OSError) as err:
        raise SystemFileError(f"{path}: not a readable SSD: {err}") from None
    root = tree.getroot()
    system = root.find("ssd:System", NS)
    if system is None:
        raise SystemFileError(f"{path}: no ssd:System element")
    components = {}
    elements = system.find("ssd:Elements", NS)
    for comp in (elements.findall("ssd:Component", NS) if elements is not None else []):
        name = comp.get("name")
        source = comp.get("source") or ""
        where = f"component {name!r}"
        fmu = _resolve(source, root_dir)
        if require_fmus and not fmu.is_file():
            raise SystemFileError(f"{where}: FMU file {source!r} not found (looked in {root_dir})")
        components[name] = Component(name, source, fmu, _connectors(comp), _bindings(comp, root_dir, where))
    if not components:
        raise SystemFileError(f"{path}: the system has no components")
    conns = system.find("ssd:Connections", NS)
    connections = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
                   for c in (conns.findall("ssd:Connection", NS) if conns is not None else [])]
    desc = SystemDescription(system.get("name") or path.stem, components, connections,
                             step_size=_step_size(root, system), archive_dir=archive_dir)
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        desc.start_time = float(exp.get("startTime", 0.0))
        desc.stop_time = float(exp.get("stopTime")) if exp.get("stopTime") else None
    return desc


def read_system(path, *, require_fmus=True):
    """The system of an .ssd file or an .ssp archive (unpacked into a temporary folder that the
    description's close() removes). A component whose FMU file is missing is refused, unless
    `require_fmus` is False (to read the structure alone)."""
    path = Path(path)
    if not path.is_file():
        raise SystemFileError(f"{path}: no such system file")
    if path.suffix.lower() != ".ssp":
        return _read_ssd(path, require_fmus=require_fmus)
    tmp = Path(tempfile.mkdtemp(prefix="drillsim-ssp-"))
    try:
        with zipfile.ZipFile(path) as z:
            z.extractall(tmp)
        ssd = tmp / "SystemStructure.ssd"
        if not ssd.is_file():
            raise SystemFileError(f"{path}: the archive holds no SystemStructure.ssd")
        return _read_ssd(ssd, archive_dir=tmp, require_fmus=require_fmus)
    except zipfile.BadZipFile:
        shutil.rmtree(tmp, ignore_errors=True)
        raise SystemFileError(f"{path}: not an .ssp (zip) archive") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def component_models(system):
    """{instance: model identifier} of an open system description's components (their
    modelDescriptions read); a component whose FMU is not readable is refused naming it."""
    from fmpy import read_model_description

    out = {}
    for name, comp in system.components.items():
        try:
            out[name] = read_model_description(str(comp.fmu)).coSimulation.modelIdentifier
        except Exception as err:
            raise SystemFileError(f"component {name!r}: {comp.fmu} is not a readable FMU: {err}") from None
    return out


def _unit(variable):
    if variable.unit:
        return variable.unit
    declared = getattr(variable, "declaredType", None)
    return getattr(declared, "unit", None) or None


def check_connections(system, model_descriptions):
    """Every problem of the system's connections against its FMUs' modelDescriptions (a list
    of messages, empty when it can run). model_descriptions: instance name → fmpy ModelDescription."""
    problems = []
    variables = {name: {v.name: v for v in md.modelVariables} for name, md in model_descriptions.items()}
    sources = {}
    for a, av, b, bv in system.connections:
        label = f"connection {a}.{av} → {b}.{bv}"
        ends = []
        for inst, var, role in ((a, av, "start"), (b, bv, "end")):
            if inst not in variables:
                problems.append(f"{label}: its {role} names no component {inst!r}")
                ends.append(None)
            elif var not in variables[inst]:
                model = model_descriptions[inst].coSimulation.modelIdentifier
                problems.append(f"{label}: {inst} ({model}) has no variable {var!r}")
                ends.append(None)
            else:
                ends.append(variables[inst][var])
        start, end = ends
        if start is None or end is None:
            continue
        if start.causality not in ("output", "calculatedParameter"):
            problems.append(f"{label}: {a}.{av} is {start.causality!r}, not an output")
        if end.causality != "input":
            problems.append(f"{label}: {b}.{bv} is {end.causality!r}, not an input")
        if start.type != end.type:
            problems.append(f"{label}: {a}.{av} is a {start.type}, {b}.{bv} a {end.type}")
        ua, ub = _unit(start), _unit(end)
        if ua and ub and ua != ub:
            problems.append(f"{label}: units differ ({a}.{av} in {ua}, {b}.{bv} in {ub})")
        if (b, bv) in sources:
            problems.append(f"{label}: {b}.{bv} is already driven by {sources[(b, bv)]}")
        sources[(b, bv)] = f"{a}.{av}"
    return problems
