"""The two-stage integrator of every boundary ODE state (the solver's Heun / SSP-RK2 step),
kept in one place for the stepper and the co-simulation units alike:

    stage 1 (predictor)   x¹ = S(xⁿ; waves at Uⁿ)
    stage 2 (corrector)   x² = S(x¹; waves at U¹)
    new state             xⁿ⁺¹ = ½ (xⁿ + x²)

where S is a law's backward-Euler (or exact) stage. What crosses between units exists once per
stage: the string's waves also at its predicted state U¹ (names with PREDICTED appended), a
partner's answers also from its predictor stage (PREDICTOR); the twins are named here."""

from drillsim.jit import jit

PREDICTED = "_predicted"   # the string's waves at its predicted state U¹ (corrector stage)
PREDICTOR = "_predictor"   # a partner's answers of its predictor stage (stage 1)


@jit
def heun_state(start, corrector):
    """The new state from the step's start and the corrector stage's result: ½ (xⁿ + x²)."""
    return 0.5 * (start + corrector)


def predicted(names):
    """The names of the string's waves at its predicted state."""
    return tuple(n + PREDICTED for n in names)


def predictor(names):
    """The names of a partner's predictor-stage answers."""
    return tuple(n + PREDICTOR for n in names)
