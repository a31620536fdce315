"""What the co-simulation tests share: an FMU built from a pythonfmu script of the test's own (no
drillsim in it), an SSD edited to put such an FMU in a drilling FMU's place, and the nRMS of a
co-simulated run's results columns against the monolithic run's."""

import zipfile
from xml.etree import ElementTree as ET

import numpy as np

from drillsim.cosim.ssp import SSD_NS, SSV_NS
from drillsim.results import RESULT_COLUMNS


def build_foreign_fmu(out, name, script):
    """out/<name>.fmu from a pythonfmu script (class `name`), checked to pack no drillsim."""
    from pythonfmu import FmuBuilder

    source = out / f"{name}.py"
    source.write_text(script)
    FmuBuilder.build_FMU(source, dest=out)
    path = out / f"{name}.fmu"
    with zipfile.ZipFile(path) as z:
        assert not any("drillsim" in n for n in z.namelist())
    return path


def swap_component(ssd, *, remove, name, source, parameters, connections):
    """Edit the SSD file in place: drop component `remove` and every connection at it, add
    component `name` (its FMU `source`, Real `parameters` bound inline) and `connections`
    [(a, av, b, bv)]. Returns the path."""
    ET.register_namespace("ssd", SSD_NS)
    ET.register_namespace("ssv", SSV_NS)
    tree = ET.parse(ssd)
    node = tree.getroot().find(f"{{{SSD_NS}}}System")
    elements = node.find(f"{{{SSD_NS}}}Elements")
    for comp in list(elements):
        if comp.get("name") == remove:
            elements.remove(comp)
    comp = ET.SubElement(elements, f"{{{SSD_NS}}}Component", {"name": name, "source": source,
                                                              "type": "application/x-fmu-sharedlibrary"})
    values = ET.SubElement(ET.SubElement(ET.SubElement(comp, f"{{{SSD_NS}}}ParameterBindings"),
                                         f"{{{SSD_NS}}}ParameterBinding"), f"{{{SSD_NS}}}ParameterValues")
    params = ET.SubElement(ET.SubElement(values, f"{{{SSV_NS}}}ParameterSet", {"version": "1.0", "name": name}),
                           f"{{{SSV_NS}}}Parameters")
    for k, v in parameters.items():
        ET.SubElement(ET.SubElement(params, f"{{{SSV_NS}}}Parameter", {"name": k}), f"{{{SSV_NS}}}Real",
                      {"value": repr(float(v))})
    conns = node.find(f"{{{SSD_NS}}}Connections")
    for c in list(conns):
        if remove in (c.get("startElement"), c.get("endElement")):
            conns.remove(c)
    for a, av, b, bv in connections:
        ET.SubElement(conns, f"{{{SSD_NS}}}Connection", {"startElement": a, "startConnector": av,
                                                         "endElement": b, "endConnector": bv})
    tree.write(ssd, xml_declaration=True, encoding="UTF-8")
    return ssd


def results_nrms(monolithic, cosimulated):
    """{column: nRMS} of each results column (RESULT_COLUMNS rows, the same output times): the
    RMS difference over the monolithic column's range (its largest value where it holds still)."""
    n = min(len(monolithic), len(cosimulated))
    a, b = monolithic[:n], cosimulated[:n]
    assert np.allclose(a[:, 0], b[:, 0], rtol=0, atol=1e-9)
    out = {}
    for j, c in enumerate(RESULT_COLUMNS[1:], start=1):
        scale = np.ptp(a[:, j]) or np.max(np.abs(a[:, j])) or 1.0
        out[c] = float(np.sqrt(np.mean((a[:, j] - b[:, j]) ** 2)) / scale)
    return out
