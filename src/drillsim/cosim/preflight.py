"""Co-simulation options checked before any FMU starts: the algorithm and extrapolation, each
communication step against the solver step the FMUs will compute for the scenario, and the
FMUs themselves — present, and built from the sources of this drillsim.

An FMU packs a copy of the drillsim package (resources/drillsim/) and its slave script; an FMU
whose packed sources differ from the installed ones was built before a source change and runs
other code than the monolithic solver beside it. Each problem is one line saying how to fix it.
"""

from __future__ import annotations

import difflib
import hashlib
import zipfile
from pathlib import Path

from drillsim.cosim import ALGORITHMS, EXTRAPOLATIONS, MAX_SOLVER_STEPS, step_refusal

PACKAGE = Path(__file__).resolve().parents[1]
SSD_NAME = "DrillingSystem.ssd"
PACKED = "resources/drillsim/"
SOURCE_SUFFIXES = (".py", ".toml")


class PreflightError(ValueError):
    """Co-simulation options the FMUs would refuse, or FMUs that cannot be used; ``problems``
    holds one line each."""

    def __init__(self, problems):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("\n".join(self.problems))


def _choice(option, value, choices):
    if value in choices:
        return None
    close = [c for c in choices if c.startswith(str(value))] or difflib.get_close_matches(str(value), choices, n=1)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return f"{option} = {value!r}: unknown; choose one of {', '.join(choices)}{hint}"


def solver_step(sc) -> float:
    """The solver step Δt (s) of scenario sc: the one every FMU computes from its parameters."""
    from drillsim.solver.model import build_model

    return build_model(sc).dt


def _digests(files) -> dict:
    """{relative path: sha256} of (relative path, bytes) pairs."""
    return {rel: hashlib.sha256(data).hexdigest() for rel, data in files}


def installed_sources() -> dict:
    """{path inside an FMU's resources: sha256} of this drillsim's package sources."""
    files = []
    for p in sorted(PACKAGE.rglob("*")):
        if p.suffix in SOURCE_SUFFIXES and p.is_file() and "__pycache__" not in p.parts:
            files.append((PACKED + p.relative_to(PACKAGE).as_posix(), p.read_bytes()))
    return _digests(files)


def packed_sources(fmu: Path) -> dict:
    """{path: sha256} of the drillsim sources and the scripts packed in an FMU's resources."""
    with zipfile.ZipFile(fmu) as z:
        names = [n for n in z.namelist()
                 if n.startswith("resources/") and n.endswith(SOURCE_SUFFIXES)
                 and (n.startswith(PACKED) or n.count("/") == 1)]
        return _digests((n, z.read(n)) for n in names)


def stale_files(fmu: Path, installed: dict) -> list[str]:
    """The sources an FMU was built from that differ from this drillsim's (or that one of the
    two lacks), as paths inside the package (`cosim/units.py`) or the slave scripts."""
    from drillsim.cosim.subsystems import FMU_NAMES, fmu_script, subsystem

    packed = packed_sources(fmu)
    scripts = {}
    for name in packed:  # the slave scripts, written from the subsystem declarations at build
        model = name.split("/", 1)[1][:-len(".py")] if name.count("/") == 1 and name.endswith(".py") else None
        if model in FMU_NAMES:
            scripts[name] = hashlib.sha256(fmu_script(subsystem(model)).encode()).hexdigest()
    wanted = {**installed, **scripts}
    packed = {k: v for k, v in packed.items() if k.startswith(PACKED) or k in scripts}
    differ = sorted(k for k in set(wanted) | set(packed) if wanted.get(k) != packed.get(k))
    return [k[len(PACKED):] if k.startswith(PACKED) else "the slave script " + k.split("/", 1)[1] for k in differ]


def check_models(models) -> Path:
    """The SSD of the FMUs in folder `models`, after checking that it and every FMU it names
    exist and were built from this drillsim's sources. Raises PreflightError."""
    from drillsim.cosim.system import read_ssd

    models = Path(models)
    rebuild = f"`python build_fmu.py --out {models}`"
    ssd = models / SSD_NAME
    if not ssd.is_file():
        raise PreflightError(f"{ssd} not found: build the FMUs first with {rebuild}")
    try:
        components, _connections, _bound = read_ssd(ssd)
    except Exception as err:  # noqa: BLE001 - any unreadable SSD is rebuilt the same way
        raise PreflightError(f"{ssd}: cannot be read ({err}): rebuild the FMUs with {rebuild}") from None
    installed = installed_sources()
    missing, stale, differing = [], [], []
    for _name, source in components.items():
        fmu = models / source if not Path(source).is_absolute() else Path(source)
        if not fmu.exists():
            fmu = models / Path(source).name
        if not fmu.is_file():
            missing.append(Path(source).name)
            continue
        try:
            files = stale_files(fmu, installed)
        except zipfile.BadZipFile:
            missing.append(f"{fmu.name} (not an FMU archive)")
            continue
        if files:
            stale.append(fmu.name)
            differing += [f for f in files if f not in differing]
    if missing:
        raise PreflightError(f"{models}: {', '.join(missing)} missing: build the FMUs with {rebuild}")
    if stale:
        shown = ", ".join(differing[:3]) + (f" and {len(differing) - 3} more" if len(differing) > 3 else "")
        raise PreflightError(f"{', '.join(stale)} in {models} were built from other drillsim sources than "
                             f"this one ({shown} differ): rebuild them with {rebuild}")
    return ssd


def check_cosim_options(sc, *, models, steps=(None,), algorithm, extrapolation, step_option="--step") -> Path:
    """Check what a co-simulation of scenario sc would be refused for, before any FMU starts:
    the algorithm, the extrapolation, each communication step (None: the solver step) and the
    FMUs in `models` (None: a system file of the caller's, checked when it is loaded). Returns
    the SSD path (None without `models`); raises PreflightError with one line per problem."""
    problems = [p for p in (_choice("--algorithm", algorithm, ALGORITHMS),
                            _choice("--extrapolation", extrapolation, EXTRAPOLATIONS)) if p]
    given = [h for h in steps if h is not None]
    if given:
        dt = solver_step(sc)
        for h in given:
            refusal = step_refusal(h, dt, MAX_SOLVER_STEPS)
            if refusal is not None:
                problems.append(f"{step_option} {h!r}: the FMUs refuse it ({refusal}): give a shorter one, "
                                f"or leave {step_option} out for the solver step {dt:.9g} s")
    if problems:
        raise PreflightError(problems)
    return None if models is None else check_models(models)
