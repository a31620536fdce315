"""Shared pieces of the modal analysis: the constant 2π and the input helpers that accept a
scenario or a steady state (drillsim.steady) and return the steady point or the built model."""

from __future__ import annotations

import math


TWO_PI = 2.0 * math.pi


def _is_steady(x) -> bool:
    return hasattr(x, "point") and hasattr(x, "model")


def _steady(sc_or_steady):
    if _is_steady(sc_or_steady):
        return sc_or_steady
    from drillsim.steady import steady_state
    return steady_state(sc_or_steady)


def _model(sc_or_steady):
    if _is_steady(sc_or_steady):
        return sc_or_steady.model
    from drillsim.solver.model import build_model
    return build_model(sc_or_steady)


def _runs(keys):
    """Index ranges [(i0, i1)) of consecutive equal keys."""
    out = []
    i0 = 0
    for i in range(1, len(keys) + 1):
        if i == len(keys) or keys[i] != keys[i0]:
            out.append((i0, i))
            i0 = i
    return out
