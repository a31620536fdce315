"""Mutation testing of the subsystem laws: change one operator or constant at a time and see
whether a test fails (the mutant is killed) or every test still passes (it survived).

    python scripts/mutate.py src/drillsim/physics/pdm.py              # every mutant of a file
    python scripts/mutate.py src/drillsim/physics/rheology.py --function _critical_reynolds
    python scripts/mutate.py src/drillsim/solver/boundary.py          # its boundary laws
    python scripts/mutate.py src/drillsim/solver/boundary.py --function _motor_newton --jit \\
        --tests tests/test_bottom_closure.py
    python scripts/mutate.py src/drillsim/physics/*.py --report docs/mutation-run.md

Mutations (one per mutant, at one place in the source): a number c -> c + 1 (0.5 -> 1.5,
1370 -> 1371); + <-> -, * <-> /, ** -> *; < <-> <=, > <-> >=, == <-> !=; and <-> or; a unary
minus dropped; `x if c else y` -> `y if c else x`; a `return e` -> `return -e` where e is not a
tuple. Docstrings, decorators and default arguments are left alone.

Each mutant is written into a copy of src/ in a temporary folder, which is put first on
PYTHONPATH for a pytest subprocess (the working tree is never touched). By default numba is
disabled (NUMBA_DISABLE_JIT=1: no compilation, a mutant costs a pytest start and the tests);
the tests a file is checked with are first run on the unmutated code and only those that pass
there count (some kernels, the SIMD rows, only run compiled). --jit compiles instead, with a
fresh numba cache per mutant (slow: tens of seconds each; for the solver's boundary laws).

Prints one line per mutant and the survivors at the end; with --report, writes them as
Markdown. Not part of CI.
"""

from __future__ import annotations

import argparse
import ast
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# the tests that exercise each file's laws directly (fast, interpreted)
TESTS = {
    "physics/rheology.py": ["tests/test_api13d_oracle.py", "tests/test_rheology.py",
                            "tests/test_robustness.py::-k::rheology or fanning"],
    "physics/pdm.py": ["tests/test_motor.py", "tests/test_robustness.py::-k::pdm"],
    "physics/nozzle.py": ["tests/test_rheology.py", "tests/test_robustness.py::-k::nozzle"],
    "physics/bit.py": ["tests/test_physics_laws.py", "tests/test_robustness.py::-k::bit"],
    "physics/drawworks.py": ["tests/test_physics_laws.py", "tests/test_robustness.py::-k::drawworks"],
    "physics/friction.py": ["tests/test_physics_laws.py", "tests/test_robustness.py::-k::friction"],
    "physics/conduit.py": ["tests/test_physics_laws.py"],
    "physics/autodriller.py": ["tests/test_autodriller.py::-k::pi or signals or limit or sum or code"],
    "physics/top_drive.py": ["tests/test_top_drive.py::-k::stage or limit"],
    "solver/boundary.py": ["tests/test_boundary_laws.py"],
    "solver/ports.py": ["tests/test_boundary_laws.py"],
}
# where a file is more than laws: the functions mutated unless --function says otherwise (the
# bottom closure's Newton and bracketed solves are numerics, checked compiled against each other
# by tests/test_bottom_closure.py)
FUNCTIONS = {
    "solver/boundary.py": ["top_fluid", "top_torsion_from_velocity", "top_axial_from_velocity",
                           "bit_on_bottom", "bit_torque_law", "bit_response", "nozzle_law",
                           "bottom_faces", "bottomhole_pressure"],
    "solver/ports.py": ["velocity_law", "drum_law", "rotary_table_law", "autodriller_samples"],
}

BINOPS = {ast.Add: (ast.Sub, "+", "-"), ast.Sub: (ast.Add, "-", "+"), ast.Mult: (ast.Div, "*", "/"),
          ast.Div: (ast.Mult, "/", "*"), ast.Pow: (ast.Mult, "**", "*")}
CMPOPS = {ast.Lt: "<=", ast.LtE: "<", ast.Gt: ">=", ast.GtE: ">", ast.Eq: "!=", ast.NotEq: "=="}
CMPSYM = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}


@dataclass
class Mutant:
    path: str          # relative to src/drillsim
    function: str
    line: int
    what: str          # "1370.0 -> 1371.0"
    start: int         # character offsets in the file's text
    end: int
    new: str


def _offsets(text):
    starts = [0]
    for line in text.splitlines(keepends=True):
        starts.append(starts[-1] + len(line))
    return starts


def _span(node, starts):
    return starts[node.lineno - 1] + node.col_offset, starts[node.end_lineno - 1] + node.end_col_offset


def _skip_nodes(tree):
    """Docstrings, decorators, default values and annotations: not mutated."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.Module, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                skip.update(id(n) for n in ast.walk(body[0]))
            if not isinstance(node, ast.Module):
                for d in node.decorator_list:
                    skip.update(id(n) for n in ast.walk(d))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for d in node.args.defaults + node.args.kw_defaults:
                    if d is not None:
                        skip.update(id(n) for n in ast.walk(d))
        if isinstance(node, ast.AnnAssign):
            skip.update(id(n) for n in ast.walk(node.annotation))
    return skip


def _enclosing_functions(tree):
    owner = {}
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for n in ast.walk(fn):
                owner.setdefault(id(n), [])
                owner[id(n)].append(fn.name)
    return {k: v[-1] for k, v in owner.items()}


def mutants_of(path: Path, functions=None, module_level=True):
    text = path.read_text()
    tree = ast.parse(text)
    starts = _offsets(text)
    skip = _skip_nodes(tree)
    owner = _enclosing_functions(tree)
    rel = str(path.relative_to(ROOT / "src" / "drillsim"))
    out = []

    def add(node, what, start, end, new):
        fn = owner.get(id(node), "<module>")
        if functions and fn not in functions:
            return
        if fn == "<module>" and not module_level:
            return
        out.append(Mutant(rel, fn, node.lineno, what, start, end, new))

    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            a, b = _span(node, starts)
            old = text[a:b]
            new = repr(node.value + 1) if isinstance(node.value, int) else repr(float(node.value) + 1.0)
            add(node, f"{old} -> {new}", a, b, new)
        elif isinstance(node, ast.BinOp) and type(node.op) in BINOPS:
            _new_op, sym, rep = BINOPS[type(node.op)]
            _la, lb = _span(node.left, starts)
            ra, _rb = _span(node.right, starts)
            gap = text[lb:ra]
            i = gap.find(sym)
            if sym == "*" and gap.find("**") == i:
                continue
            if i < 0:
                continue
            add(node, f"{sym} -> {rep}", lb + i, lb + i + len(sym), rep)
        elif isinstance(node, ast.AugAssign) and type(node.op) in BINOPS:
            _new_op, sym, rep = BINOPS[type(node.op)]
            _ta, tb = _span(node.target, starts)
            va, _vb = _span(node.value, starts)
            gap = text[tb:va]
            i = gap.find(sym + "=")
            if i >= 0:
                add(node, f"{sym}= -> {rep}=", tb + i, tb + i + len(sym), rep)
        elif isinstance(node, ast.Compare):
            left = node.left
            for op, right in zip(node.ops, node.comparators):
                if type(op) in CMPOPS:
                    _la, lb = _span(left, starts)
                    ra, _rb = _span(right, starts)
                    gap = text[lb:ra]
                    sym = CMPSYM[type(op)]
                    i = gap.find(sym)
                    if i >= 0:
                        add(node, f"{sym} -> {CMPOPS[type(op)]}", lb + i, lb + i + len(sym), CMPOPS[type(op)])
                left = right
        elif isinstance(node, ast.BoolOp):
            sym, rep = ("and", "or") if isinstance(node.op, ast.And) else ("or", "and")
            _la, lb = _span(node.values[0], starts)
            ra, _rb = _span(node.values[1], starts)
            gap = text[lb:ra]
            m = re.search(rf"\b{sym}\b", gap)
            if m:
                add(node, f"{sym} -> {rep}", lb + m.start(), lb + m.end(), rep)
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub) \
                and not isinstance(node.operand, ast.Constant):
            a, _b = _span(node, starts)
            oa, _ob = _span(node.operand, starts)
            add(node, "unary - dropped", a, oa, "")
        elif isinstance(node, ast.IfExp):
            ba, bb = _span(node.body, starts)
            oa, ob = _span(node.orelse, starts)
            a, b = _span(node, starts)
            seg = text[a:b]
            body, orelse = text[ba:bb], text[oa:ob]
            new = orelse + seg[bb - a:oa - a] + body
            add(node, "x if c else y -> y if c else x", a, b, new)
        elif isinstance(node, ast.Return) and node.value is not None \
                and not isinstance(node.value, ast.Tuple):
            a, b = _span(node.value, starts)
            add(node, "return e -> return -e", a, b, f"-({text[a:b]})")
    out.sort(key=lambda m: (m.path, m.start))
    return out


def _pytest_args(tests):
    """Split 'file::-k::expr' entries into pytest runs: [(files, k-expression or None)]."""
    runs = []
    for t in tests:
        if "::-k::" in t:
            f, expr = t.split("::-k::")
            runs.append(([f], expr))
        else:
            runs.append(([t], None))
    return runs


def _run_pytest(src_copy, tests, jit, deselect=(), junit=None, cache_dir=None, stop_first=True):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src_copy) + os.pathsep + env.get("PYTHONPATH", "")
    env["DRILLSIM_STEADY_CACHE"] = "0"
    if jit:
        env.pop("NUMBA_DISABLE_JIT", None)
        env["NUMBA_CACHE_DIR"] = cache_dir
    else:
        env["NUMBA_DISABLE_JIT"] = "1"
    failed_any = False
    for i, (files, expr) in enumerate(_pytest_args(tests)):
        if not (ROOT / files[0]).exists():
            continue
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--no-header",
               "-o", "addopts=", *files]
        if expr:
            cmd += ["-k", expr]
        if stop_first:
            cmd += ["-x"]
        for d in deselect:
            cmd += ["--deselect", d]
        if junit:
            cmd += [f"--junitxml={junit}.{i}.xml"]
        r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        if r.returncode not in (0, 5):   # 5: nothing collected
            failed_any = True
            if stop_first:
                return True, r.stdout[-2000:]
    return failed_any, ""


def _forked_pytest(src_copy, tests, deselect):
    """_run_pytest without a new interpreter: a forked child of this process (numpy, scipy,
    hypothesis, numba and pytest already imported, drillsim not) imports the mutated copy."""
    pid = os.fork()
    if pid == 0:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            sys.path.insert(0, str(src_copy))
            os.chdir(ROOT)
            import pytest
            for files, expr in _pytest_args(tests):
                if not (ROOT / files[0]).exists():
                    continue
                cmd = ["-q", "-p", "no:cacheprovider", "--no-header", "-o", "addopts=", "-x", *files]
                if expr:
                    cmd += ["-k", expr]
                for d in deselect:
                    cmd += ["--deselect", d]
                if pytest.main(cmd) not in (0, 5):
                    os._exit(1)
            os._exit(0)
        except BaseException:
            os._exit(1)
    _pid, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status) != 0


def _baseline_failures(src_copy, tests, jit, tmp, cache_dir):
    junit = str(Path(tmp) / "baseline")
    _run_pytest(src_copy, tests, jit, junit=junit, cache_dir=cache_dir, stop_first=False)
    failing = []
    for xml in Path(tmp).glob("baseline.*.xml"):
        for case in ET.parse(xml).getroot().iter("testcase"):
            if case.find("failure") is not None or case.find("error") is not None:
                cls = case.get("classname", "")
                file = cls.replace(".", "/") + ".py"
                failing.append(f"{file}::{case.get('name')}")
        xml.unlink()
    return failing


def _hand_made(args):
    (path,) = args.files
    path = path.resolve()
    rel = str(path.relative_to(ROOT / "src" / "drillsim"))
    old, new = args.edit
    text = path.read_text()
    if text.count(old) != 1:
        raise SystemExit(f"{rel}: {old!r} occurs {text.count(old)} times, not once")
    tests = args.tests or TESTS.get(rel, [])
    with tempfile.TemporaryDirectory(prefix="drillsim-mutants-") as tmp:
        src_copy = Path(tmp) / "src"
        shutil.copytree(ROOT / "src", src_copy, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        cache = str(Path(tmp) / "numba")
        deselect = _baseline_failures(src_copy, tests, args.jit, tmp, cache)
        shutil.rmtree(cache, ignore_errors=True)
        (src_copy / "drillsim" / rel).write_text(text.replace(old, new))
        failing = _baseline_failures(src_copy, tests, args.jit, tmp, str(Path(tmp) / "numba-mutant"))
    failing = sorted(set(failing) - set(deselect))
    print(f"{rel}: {old!r} -> {new!r}: {len(failing)} tests fail"
          f"{' (compiled)' if args.jit else ' (interpreted)'}")
    for f in failing:
        print(f"  {f}")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", type=Path)
    ap.add_argument("--function", action="append", help="only mutants inside this function (repeatable)")
    ap.add_argument("--tests", action="append", help="test files instead of the table's (repeatable)")
    ap.add_argument("--jit", action="store_true", help="compile with numba instead of interpreting")
    ap.add_argument("--list", action="store_true", help="list the mutants and stop")
    ap.add_argument("--report", type=Path, help="write the survivors as Markdown here")
    ap.add_argument("--edit", nargs=2, metavar=("OLD", "NEW"),
                    help="one hand-made mutant: replace the text OLD (once in the one file given) "
                         "by NEW and report every test that fails")
    args = ap.parse_args(argv)
    if args.edit:
        return _hand_made(args)
    if not args.jit and not args.list:
        # what every forked mutant run needs, imported once (drillsim itself is not)
        os.environ["NUMBA_DISABLE_JIT"] = "1"
        os.environ["DRILLSIM_STEADY_CACHE"] = "0"
        import hypothesis  # noqa: F401
        import numba  # noqa: F401
        import numpy  # noqa: F401
        import pytest  # noqa: F401
        import scipy.optimize  # noqa: F401

    results = []
    with tempfile.TemporaryDirectory(prefix="drillsim-mutants-") as tmp:
        src_copy = Path(tmp) / "src"
        shutil.copytree(ROOT / "src", src_copy, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        for path in args.files:
            path = path.resolve()
            rel = str(path.relative_to(ROOT / "src" / "drillsim"))
            only = args.function or FUNCTIONS.get(rel)
            mutants = mutants_of(path, set(only) if only else None)
            tests = args.tests or TESTS.get(rel, [])
            print(f"{rel}: {len(mutants)} mutants, tests {tests}", flush=True)
            if args.list:
                for m in mutants:
                    print(f"  {m.path}:{m.line} {m.function}: {m.what}")
                continue
            target = src_copy / "drillsim" / rel
            original = path.read_text()
            cache = str(Path(tmp) / "numba-baseline")
            deselect = _baseline_failures(src_copy, tests, args.jit, tmp, cache)
            if deselect:
                print(f"  not counted (fail unmutated{' compiled' if args.jit else ' interpreted'}): "
                      f"{len(deselect)} tests", flush=True)
            for k, m in enumerate(mutants):
                target.write_text(original[:m.start] + m.new + original[m.end:])
                cache = str(Path(tmp) / f"numba-{k}")
                t0 = time.time()
                if args.jit:
                    killed, _out = _run_pytest(src_copy, tests, True, deselect=deselect, cache_dir=cache)
                else:
                    killed = _forked_pytest(src_copy, tests, deselect)
                shutil.rmtree(cache, ignore_errors=True)
                results.append((m, killed))
                print(f"  {'killed  ' if killed else 'SURVIVED'} {m.path}:{m.line} {m.function}: {m.what}"
                      f"  ({time.time() - t0:.1f} s)", flush=True)
            target.write_text(original)
    if args.list:
        return 0
    survivors = [m for m, k in results if not k]
    print(f"\n{len(results)} mutants, {len(results) - len(survivors)} killed, {len(survivors)} survived")
    for m in survivors:
        print(f"  {m.path}:{m.line} {m.function}: {m.what}")
    if args.report:
        lines = [f"{len(results)} mutants, {len(results) - len(survivors)} killed, {len(survivors)} survived", ""]
        lines += [f"- `{m.path}:{m.line}` `{m.function}`: `{m.what}`" for m in survivors]
        args.report.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
