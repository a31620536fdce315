"""Makes the drillsim package packed in this FMU's resources importable from a stable per-user
path, so that numba's on-disk cache (keyed by source path) survives the fresh extraction folder
every FMU instantiation gets. A process that already imported drillsim keeps it."""

import compileall
import hashlib
import os
import py_compile
import shutil
import sys
import tempfile


def _stable_copy(packed):
    digest = hashlib.sha256()
    for root, dirs, files in os.walk(packed):
        dirs.sort()
        for name in sorted(files):
            if name.endswith((".py", ".toml")):
                path = os.path.join(root, name)
                digest.update(os.path.relpath(path, packed).encode())
                with open(path, "rb") as f:
                    digest.update(f.read())
    base = os.path.join(os.path.expanduser("~"), ".cache", "drillsim", "fmu-src", digest.hexdigest()[:16])
    if not os.path.isdir(os.path.join(base, "drillsim")):
        os.makedirs(os.path.dirname(base), exist_ok=True)
        tmp = tempfile.mkdtemp(dir=os.path.dirname(base))
        shutil.copytree(packed, os.path.join(tmp, "drillsim"))
        # bytecode now, once: a host with PYTHONDONTWRITEBYTECODE would recompile every start
        compileall.compile_dir(os.path.join(tmp, "drillsim"), quiet=2,
                               invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
        try:
            os.replace(tmp, base)
        except OSError:  # another process won the race: use its copy
            shutil.rmtree(tmp, ignore_errors=True)
    return base


if "drillsim" not in sys.modules:
    _packed = os.path.join(os.path.dirname(os.path.abspath(__file__)), "drillsim")
    if os.path.isdir(_packed):
        sys.path.insert(0, _stable_copy(_packed))


_KEPT = []


def keep_alive(namespace):
    """Hold one more reference to an FMU script's globals. pythonfmu's binary re-executes the
    script on every instantiation and releases a reference to its globals it never took
    (findClass decrements the borrowed module dict), so a second instance of the same FMU in one
    process would find that dict freed. Each execution of the script calls this once, which
    balances the books."""
    _KEPT.append(namespace)
