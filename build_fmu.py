"""Build the project's FMI 2.0 co-simulation FMUs into models/.

    python build_fmu.py                 # all seven
    python build_fmu.py --only Bit Pdm  # some
    python build_fmu.py --out DIR

Each FMU packs the shared solver (src/drillsim) with its thin slave, a pythonfmu script written
from the subsystem's declaration (drillsim.cosim.subsystems) and the loader in fmu_src/, then its
modelDescription.xml is completed: UnitDefinitions (SI base-unit exponents, display units rpm,
m/h, kN, kN·m, bar, L/s), unit / displayUnit / min / max on every Real, InitialUnknowns, and the
DefaultExperiment (0 … 60 s at the solver's natural step). `fmpy validate` is clean on each.

On Linux the binary a host loads is the project's FMI front (fmu_src/fmi2_front.c, compiled here
with the system's C compiler): it forwards every call to pythonfmu's binary, packed beside it as
<modelIdentifier>_pythonfmu.so, returns fmi2Error for a call the slave refused (pythonfmu itself
can only report fmi2Fatal), and keeps pythonfmu's exit from corrupting the host's heap.
`--no-front` packs pythonfmu's binary alone.

Each FMU also records the Python it was built with (resources/drillsim_python.txt: libpython,
home, site-packages, the numba cache folder; fmu_src/drillsim_python_record.py, packed beside
it): the front loads that interpreter in a host that has no Python, so a C host needs no
environment set-up (docs/fmus.md, "Hosts without Python").
"""

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "src"))
sys.path.insert(0, str(HERE / "fmu_src"))

from drillsim.cosim.subsystems import (  # noqa: E402  (the one list of the subsystems)
    FMU_NAMES, SYSTEMS, UNITS as UNIT_CLASSES, element_subsystem, fmu_script, subsystem, system_components,
)

# unit name → (base-unit exponents, display units {name: factor})
UNITS = {
    "1": ({}, {}),
    "s": ({"s": 1}, {}),
    "m": ({"m": 1}, {"mm": 1e3}),
    "m2": ({"m": 2}, {}),
    "m/s": ({"m": 1, "s": -1}, {"m/h": 3600.0}),
    "m3/s": ({"m": 3, "s": -1}, {"L/s": 1e3}),
    "kg/s": ({"kg": 1, "s": -1}, {}),
    "kg/m3": ({"kg": 1, "m": -3}, {}),
    "kg.m2": ({"kg": 1, "m": 2}, {}),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, {"bar": 1e-5, "MPa": 1e-6}),
    "Pa.s^n": ({"kg": 1, "m": -1, "s": -1}, {}),  # exponent of s is the flow index n; SI for n = 1
    "Pa.s/m3": ({"kg": 1, "m": -4, "s": -1}, {}),
    "N": ({"kg": 1, "m": 1, "s": -2}, {"kN": 1e-3}),
    "N.s/m": ({"kg": 1, "s": -1}, {}),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, {"kN.m": 1e-3}),
    "N.m.s": ({"kg": 1, "m": 2, "s": -1}, {}),
    "rad/s": ({"rad": 1, "s": -1}, {"rpm": 30.0 / math.pi}),
    "m2/s2": ({"m": 2, "s": -2}, {}),
    "m2/(kg.s)": ({"kg": -1, "m": 2, "s": -1}, {}),
    "1/(m.s)": ({"m": -1, "s": -1}, {}),
    "m/(N.s)": ({"kg": -1, "s": 1}, {}),
    "kg.s/m2": ({"kg": 1, "m": -2, "s": 1}, {}),
    "1/(N.m.s)": ({"kg": -1, "m": -2, "s": 1}, {}),
    # the autodriller's gains: N·m of control torque per unit of its signal (and per unit·s)
    "N.m/N": ({"m": 1}, {}),
    "N.m/(N.s)": ({"m": 1, "s": -1}, {}),
    "N.m/Pa": ({"m": 3}, {}),
    "N.m/(Pa.s)": ({"m": 3, "s": -1}, {}),
    "N.s": ({"kg": 1, "m": 1, "s": -1}, {}),
    "N.m/s": ({"kg": 1, "m": 2, "s": -3}, {}),
    "Hz": ({"s": -1}, {}),   # the top drive's filter corner frequency
}
DISPLAY = {"rad/s": "rpm", "m/s": "m/h", "N": "kN", "N.m": "kN.m", "Pa": "bar"}


def integer_bounds(integer, v):
    """min / max on an Integer variable's element (None: not an Integer)."""
    if integer is None:
        return
    if v.minimum is not None:
        integer.set("min", str(int(v.minimum)))
    if v.maximum is not None:
        integer.set("max", str(int(v.maximum)))


def output_dependencies(svs, index):
    """The ModelStructure entry of output `index` (1-based): every output is computed in doStep
    from the inputs of the step before, none depends directly on an input (FMI 2.0 §3.2.2.8:
    an empty list), so a master sees no algebraic loop between the FMUs."""
    return {"index": str(index), "dependencies": ""}


def initial_dependencies(svs, index):
    """The InitialUnknowns entry of `index`: at initialisation outputs and calculated parameters
    come from the steady state of the parameters alone (the inputs take their steady values)."""
    parameters = [i + 1 for i, sv in enumerate(svs) if sv.get("causality") == "parameter"]
    return {"index": str(index), "dependencies": " ".join(map(str, parameters)),
            "dependenciesKind": " ".join(["dependent"] * len(parameters))}


def complete_model_description(xml_bytes, unit_class):
    """Add units, bounds and InitialUnknowns to pythonfmu's modelDescription.xml."""
    root = ET.fromstring(xml_bytes)
    table = {v.name: v for v in unit_class.variables()}
    used = set()
    svs = root.find("ModelVariables").findall("ScalarVariable")
    for sv in svs:
        v = table[sv.get("name")]
        real = sv.find("Real")
        if real is None:
            integer_bounds(sv.find("Integer"), v)
            continue
        real.set("unit", v.unit or "1")
        used.add(v.unit or "1")
        if v.unit in DISPLAY:
            real.set("displayUnit", DISPLAY[v.unit])
        if v.minimum is not None:
            real.set("min", repr(float(v.minimum)))
        if v.maximum is not None:
            real.set("max", repr(float(v.maximum)))
    # UnitDefinitions go right after the co-simulation / log-category header elements
    unit_defs = ET.Element("UnitDefinitions")
    for name in sorted(used):
        base, displays = UNITS[name]
        u = ET.SubElement(unit_defs, "Unit", {"name": name})
        ET.SubElement(u, "BaseUnit", {k: str(e) for k, e in base.items()})
        for dname, factor in displays.items():
            ET.SubElement(u, "DisplayUnit", {"name": dname, "factor": repr(factor)})
    children = list(root)
    idx = next(i for i, c in enumerate(children) if c.tag not in ("CoSimulation", "ModelExchange"))
    root.insert(idx, unit_defs)
    # ModelStructure: outputs and initial unknowns (every output is computed at initialisation)
    structure = root.find("ModelStructure")
    outputs = [i + 1 for i, sv in enumerate(svs) if sv.get("causality") == "output"]
    calculated = [i + 1 for i, sv in enumerate(svs) if sv.get("causality") == "calculatedParameter"]
    for child in list(structure):
        structure.remove(child)
    out_node = ET.SubElement(structure, "Outputs")
    init_node = ET.SubElement(structure, "InitialUnknowns")
    for i in outputs:
        ET.SubElement(out_node, "Unknown", output_dependencies(svs, i))
    for i in sorted(outputs + calculated):  # FMI 2.0 §3.2.2.8: outputs and calculated parameters
        ET.SubElement(init_node, "Unknown", initial_dependencies(svs, i))
    if not outputs:
        structure.remove(out_node)
        structure.remove(init_node)
    for el in root.iter():  # drop pythonfmu's whitespace so the pretty-printer starts clean
        if el.text is not None and not el.text.strip():
            el.text = None
        if el.tail is not None and not el.tail.strip():
            el.tail = None
    text = ET.tostring(root, encoding="UTF-8")
    return minidom.parseString(text).toprettyxml(indent="  ", encoding="UTF-8")


class BuildError(RuntimeError):
    """An FMU cannot be built; the message says why."""


def compile_front(out_path):
    """Compile fmu_src/fmi2_front.c into the shared library `out_path` (Linux)."""
    import fmpy

    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise BuildError("no C compiler (cc or gcc, or $CC) to build the FMI front: install one, "
                         "or pass --no-front to pack pythonfmu's binary alone")
    headers = Path(fmpy.__file__).parent / "c-code"
    cmd = [cc, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", f"-I{headers}",
           str(HERE / "fmu_src" / "fmi2_front.c"), "-o", str(out_path), "-ldl", "-lpthread"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"compiling the FMI front failed ({' '.join(cmd)}):\n{proc.stderr}")
    return Path(out_path)


PYTHON_RECORD = "resources/drillsim_python.txt"


def python_record():
    """The record of the Python running this build (fmu_src/drillsim_python_record.py), which the
    FMI front loads in a host without one."""
    from drillsim_python_record import NoSharedLibpython, record

    try:
        return record()
    except NoSharedLibpython as err:
        raise BuildError(f"{err} (or pass --no-front)") from None


INPUT_DERIVATIVES = "resources/drillsim_input_derivatives.txt"


def input_derivatives(xml_bytes, unit_class):
    """(table, modelDescription): the inputs whose first derivative the FMI front takes, each with
    the twin it extrapolates ("value-reference twin-value-reference" lines: the string's waves at
    a step's start and at its predicted state), and the modelDescription declaring
    canInterpolateInputs where there are any."""
    from drillsim.cosim.units import PREDICTED

    inputs = {v.name for v in unit_class.variables() if v.causality == "input"}
    vr = {sv.get("name"): sv.get("valueReference")
          for sv in ET.fromstring(xml_bytes).find("ModelVariables").findall("ScalarVariable")}
    pairs = [(vr[n], vr[n + "_predicted"]) for n in PREDICTED if n in inputs and n + "_predicted" in inputs]
    if pairs:
        xml_bytes = xml_bytes.replace(b'canInterpolateInputs="false"', b'canInterpolateInputs="true"', 1)
    return "".join(f"{a} {b}\n" for a, b in pairs), xml_bytes


def _rewrite_fmu(fmu_path, unit_class, front=None):
    """Complete the modelDescription; with `front` (a compiled fmi2_front), make it the linux64
    binary, keep pythonfmu's beside it as <modelIdentifier>_pythonfmu.so and record this Python."""
    with zipfile.ZipFile(fmu_path) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    entries["modelDescription.xml"] = complete_model_description(entries["modelDescription.xml"], unit_class)
    if front is not None:
        entries[PYTHON_RECORD] = python_record().encode("utf-8")
        table, entries["modelDescription.xml"] = input_derivatives(entries["modelDescription.xml"], unit_class)
        if table:
            entries[INPUT_DERIVATIVES] = table.encode("ascii")
    if front is not None:
        identifier = fmu_path.stem
        binary = f"binaries/linux64/{identifier}.so"
        if binary not in entries:
            raise BuildError(f"{fmu_path.name} has no {binary} to put the FMI front before")
        entries[f"binaries/linux64/{identifier}_pythonfmu.so"] = entries[binary]
        entries[binary] = Path(front).read_bytes()
    tmp = fmu_path.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(name, data)
    os.replace(tmp, fmu_path)


def build(name, out_dir, front=True):
    """Build one FMU; returns its path. `front`: put the FMI front before pythonfmu's binary on
    Linux (True), or pack pythonfmu's binary alone (False)."""
    return build_subsystem(subsystem(name), out_dir, front)


def build_element(element, out_dir, front=True):
    """Build the FMU of the drilling system with a port element (drillsim.port_elements) from its
    declaration: the module that declares it is packed beside the script. Returns its path."""
    module = sys.modules[element.reference()[0]]
    return build_subsystem(element_subsystem(element), out_dir, front, extra_files=(Path(module.__file__),))


def build_subsystem(sub, out_dir, front=True, extra_files=()):
    """Build the FMU of a subsystem declaration (cosim.subsystems.Subsystem), with `extra_files`
    packed beside its script; returns its path."""
    from pythonfmu import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="drillsim_fmu_") as tmp:
        # a clean copy of the package: no caches, no build leftovers
        pkg = Path(tmp) / "drillsim"
        shutil.copytree(HERE / "src" / "drillsim", pkg,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc"))
        script = Path(tmp) / f"{sub.model}.py"   # the slave, written from the subsystem's declaration
        script.write_text(fmu_script(sub))
        path = FmuBuilder.build_FMU(script, dest=out_dir,
                                    project_files=[HERE / "fmu_src" / "drillsim_fmu_loader.py",
                                                   HERE / "fmu_src" / "drillsim_python_record.py", pkg,
                                                   *extra_files],
                                    canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                                    canHandleVariableCommunicationStepSize=True)
        front_so = compile_front(Path(tmp) / "front.so") if front and sys.platform.startswith("linux") else None
        _rewrite_fmu(Path(path), sub.unit, front_so)
    return Path(path)


def variable_tables():
    """Markdown tables of every FMU's variables, from the same tables the FMUs are built from."""
    from drillsim.cosim.units import CALCULATED_PARAMETERS, SCENARIO_PARAMETERS

    def table(variables):
        rows = ["| name | causality | unit | display | description |", "|---|---|---|---|---|"]
        for v in variables:
            unit = v.unit or ("—" if v.kind != "real" else "1")
            rows.append(f"| `{v.name}` | {v.causality} | {unit} | {DISPLAY.get(v.unit, '')} | {v.description} |")
        return "\n".join(rows)

    parts = ["### Parameters of every FMU\n", table(SCENARIO_PARAMETERS + CALCULATED_PARAMETERS), ""]
    for name in FMU_NAMES:
        cls = UNIT_CLASSES[name]
        parts += [f"### {name}\n", cls.DESCRIPTION + "\n", table(cls.VARIABLES), ""]
    return "\n".join(parts)


#: The scenario each SSP system is written for (bound on every component; a run may rebind it).
SYSTEM_SCENARIOS = {"DrillingSystem": "paper", "DrillingSystemControlled": "fig13-autodriller"}


def write_system(out_dir, system="DrillingSystem"):
    """models/<system>.ssd (FMUs beside it; the coordinator's) and models/<system>.ssp (for other
    engines: the SSD as SystemStructure.ssd, standalone — the run bound without a String too —
    with the FMUs under resources/)."""
    from drillsim.cosim.system import write_ssd, write_ssp

    out_dir = Path(out_dir)
    scenario = SYSTEM_SCENARIOS[system]
    ssd = write_ssd(out_dir / f"{system}.ssd", system=system, scenario=scenario, fmu_folder=".")
    with tempfile.TemporaryDirectory() as tmp:
        inner = write_ssd(Path(tmp) / "SystemStructure.ssd", system=system, scenario=scenario,
                          fmu_folder="resources", standalone=True)
        write_ssp(out_dir / f"{system}.ssp", out_dir, inner, system=system)
    return ssd


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=FMU_NAMES, help="build only these FMUs")
    parser.add_argument("--out", default=str(HERE / "models"), help="output folder (default models/)")
    parser.add_argument("--no-front", action="store_true",
                        help="pack pythonfmu's binary alone, without the FMI front (refused calls are "
                             "then logged but return fmi2OK, and a C host may abort at exit)")
    parser.add_argument("--print-variables", action="store_true",
                        help="print the variable tables (Markdown) for docs/fmus.md and exit")
    args = parser.parse_args(argv)
    if args.print_variables:
        print(variable_tables())
        return
    for name in args.only or FMU_NAMES:
        try:
            path = build(name, args.out, front=not args.no_front)
        except BuildError as err:
            sys.exit(f"build_fmu.py: {name}: {err}")
        print(f"built {path}")
    out = Path(args.out)
    for system in SYSTEMS:
        if all((out / f"{m}.fmu").exists() for m in system_components(system).values()):
            print(f"wrote {write_system(out, system)}")


if __name__ == "__main__":
    main()
