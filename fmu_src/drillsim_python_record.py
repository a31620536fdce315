"""The record of a Python interpreter an FMU's FMI front can load in a host that has none:

    libpython=PATH          the shared library, loaded globally before pythonfmu's binary
    home=PATH               sys.base_prefix: the embedded interpreter's home
    stdlib=PATH             its standard library (checked before the interpreter starts)
    site=PATH               a site-packages folder (one line each, .pth files honoured)
    numba_cache_dir=PATH    where the compiled kernels are cached

build_fmu.py writes it into each FMU as resources/drillsim_python.txt for the interpreter it
runs in. Run as a script with a Python of your choice it prints that Python's record: the front
does so for the interpreter DRILLSIM_FMU_PYTHON names. Standard library only."""

import os
import site
import sys
import sysconfig


class NoSharedLibpython(RuntimeError):
    """This interpreter was built without a shared libpython: no non-Python host can embed it."""


def record():
    """This interpreter's record, as the text of resources/drillsim_python.txt."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    libpython = os.path.join(libdir, name)
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not os.path.isfile(libpython):
        raise NoSharedLibpython(f"{sys.executable} has no shared libpython ({libpython or 'none'}): "
                                "a non-Python FMI host needs a Python built with --enable-shared")
    lines = [f"# Python {sys.version.split()[0]} of {sys.executable}",
             f"libpython={libpython}", f"home={sys.base_prefix}", f"stdlib={sysconfig.get_path('stdlib')}"]
    sites = list(site.getsitepackages())
    user = site.getusersitepackages()
    if site.ENABLE_USER_SITE and os.path.isdir(user):
        sites.append(user)
    lines += [f"site={p}" for p in sites if os.path.isdir(p)]
    cache = os.environ.get("NUMBA_CACHE_DIR")
    if not cache:
        try:  # drillsim sets its per-user cache folder when imported
            import drillsim  # noqa: F401
            cache = os.environ.get("NUMBA_CACHE_DIR")
        except ImportError:
            cache = None
    if cache:
        lines.append(f"numba_cache_dir={cache}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    try:
        sys.stdout.write(record())
    except NoSharedLibpython as err:
        sys.exit(str(err))
