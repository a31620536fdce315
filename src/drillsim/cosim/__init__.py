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
    be a finite number > 0 (any such step is taken, as whole solver steps and one shorter step
    of the rest: step_split); the units that march the solver through it take at most
    max_steps (MAX_SOLVER_STEPS) whole steps. The units check every step with this, and the
    command line checks a step before any FMU starts (with the limit: the string marches)."""
    import math

    if not (h > 0.0 and math.isfinite(h)):
        return f"communication step {h!r} s: must be a finite number > 0"
    if max_steps is not None and step_split(h, solver_step)[0] > max_steps:
        return (f"communication step {h!r} s: {float(h / solver_step):.3g} solver steps of {solver_step!r} s, "
                "more than 2**53")
    return None


def step_split(h, solver_step):
    """(whole solver steps, rest) making up a communication step h > 0: h itself when it is a
    whole multiple of the solver step (to 1e-6 of a step: a host's time base, libcosim's
    integer nanoseconds, rounds it), else the whole steps it holds and one shorter step of the
    rest (0 < rest < Δt), so that any positive step is taken within the Courant limit."""
    import math

    n = h / solver_step
    whole = round(n)
    if whole >= 1 and abs(n - whole) <= 1e-6 * max(1.0, n):
        return int(whole), 0.0
    steps = math.floor(n)
    rest = h - steps * solver_step
    if not 0.0 < rest < solver_step:  # n just below a whole number, by rounding
        return (int(steps) + 1, 0.0) if rest >= solver_step else (int(steps), 0.0)
    return int(steps), rest
