"""Co-simulation: the FMU units, their slaves, the SSP system and the coordinator.

The coordinator's choices live here so that the command line can offer them without importing
fmpy (drillsim.cosim.coordinator documents what each does)."""

ALGORITHMS = ("gauss-seidel", "iterative", "jacobi")
EXTRAPOLATIONS = ("linear", "none")

#: Past this many solver steps in one communication step h / Δt is no longer a whole number a
#: float can tell.
MAX_SOLVER_STEPS = 2 ** 53


def step_refusal(h, solver_step, max_steps=None):
    """Why a unit refuses communication step h (s) at solver step Δt (s), or None: a step must
    be a finite number > 0 and a whole multiple of Δt; the units that march the solver through
    it take at most max_steps (MAX_SOLVER_STEPS) of them. The units check every step with this,
    and the command line checks a step before any FMU starts (with the limit: the string
    marches)."""
    import math

    if not (h > 0.0 and math.isfinite(h)):
        return f"communication step {h!r} s: must be a finite number > 0"
    n = h / solver_step
    if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 1:
        return f"communication step {h!r} s: must be a whole multiple of the solver step {solver_step!r} s"
    if max_steps is not None and round(n) > max_steps:
        return (f"communication step {h!r} s: {float(round(n)):.3g} solver steps of {solver_step!r} s, "
                "more than 2**53")
    return None
