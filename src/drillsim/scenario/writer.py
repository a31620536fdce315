"""A loaded scenario written back as TOML: every key as a run uses it (bases merged, overrides
applied, defaults filled in), which :func:`~drillsim.scenario.load_scenario` reads back to the
same scenario. Written with tomli-w: floats as their shortest exact text, so nothing rounds."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import tomli_w


def _without_none(value: Any) -> Any:
    """TOML has no null: an unset optional value is left out, and reads back unset."""
    if isinstance(value, Mapping):
        return {k: _without_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_without_none(v) for v in value]
    return value


def scenario_toml(sc: Mapping, header: str = "") -> str:
    """The TOML text of scenario sc (as load_scenario returns it), self-contained: meta.base is
    left out, since every value of the base is written out. `header`: comment lines above it."""
    doc = _without_none(sc)
    doc["meta"] = {k: v for k, v in doc["meta"].items() if k != "base"}
    comment = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return comment + ("\n" if comment else "") + tomli_w.dumps(doc)
