"""Read a scenario: TOML file (or shipped name) → base inheritance → overrides → validation.

``load_scenario`` returns a plain nested dict (JSON-serialisable: lists, not arrays) with every key
of :data:`~drillsim.scenario.schema.SCHEMA` present and the defaults filled in. Every problem found
is collected; a :class:`ScenarioError` carries them all, one line each, naming the dotted key and
the offending value.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import numbers
import os
import re
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from .schema import SCHEDULE_KINDS, SCHEMA, TABLES, Field, item_fields, table_fields

__all__ = [
    "ScenarioError",
    "load_scenario",
    "shipped_scenarios",
    "schedule_arrays",
    "scenario_value",
    "SCENARIO_DIR",
]

#: Directory of the shipped scenario files.
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

_BAD = object()  # marks a value that failed validation (never returned: we raise)


class ScenarioError(Exception):
    """A scenario could not be read or is invalid. ``problems`` holds one line per problem."""

    def __init__(self, problems: str | Iterable[str]):
        if isinstance(problems, str):
            problems = [problems]
        self.problems: list[str] = [str(p) for p in problems]
        super().__init__("\n".join(self.problems))

    def __str__(self) -> str:
        return "\n".join(self.problems)


# ---------------------------------------------------------------------------------------------
# Formatting


def _fmt(value: Any, limit: int = 120) -> str:
    """TOML-like one-line text of a value, for messages."""

    def f(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, numbers.Integral):
            return str(int(v))
        if isinstance(v, float):
            if math.isnan(v):
                return "nan"
            if math.isinf(v):
                return "inf" if v > 0 else "-inf"
            return repr(float(v))
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(f(x) for x in v) + "]"
        if isinstance(v, Mapping):
            return "{" + ", ".join(f"{k} = {f(x)}" for k, x in v.items()) + "}"
        if v is None:
            return "none"
        return repr(v)

    text = f(value).replace("\n", "\\n")
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _g(x: float) -> str:
    return repr(float(x))


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _suggest(name: str, options: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(options), n=1)
    return f" (did you mean {close[0]}?)" if close else ""


# ---------------------------------------------------------------------------------------------
# Files, names, bases


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenarios, sorted."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def _looks_like_path(ref: str) -> bool:
    return ref.endswith(".toml") or "/" in ref or "\\" in ref or os.sep in ref


def _locate(ref: str | os.PathLike, relative_to: Path | None, context: str = "") -> Path:
    """File of a scenario reference: a shipped name or a path (relative to ``relative_to``)."""
    if isinstance(ref, os.PathLike):
        p = Path(ref)
    elif not isinstance(ref, str):
        raise ScenarioError(f"{context}scenario {_fmt(ref)}: must be a name or a path")
    elif _looks_like_path(ref):
        p = Path(ref)
    elif ref in shipped_scenarios():
        return SCENARIO_DIR / f"{ref}.toml"
    elif relative_to is None and Path(ref).is_file():
        p = Path(ref)
    else:
        raise ScenarioError(
            f"{context}unknown scenario {_fmt(ref)}: not a shipped scenario "
            f"({', '.join(shipped_scenarios())}) nor a .toml file{_suggest(ref, shipped_scenarios())}"
        )
    if relative_to is not None and not p.is_absolute():
        p = relative_to / p
    return p


# Parsed documents by file content: an FMU re-reads its scenario on every parameter it is
# given, and parsing is most of the cost of a load. Keyed by the bytes themselves, so an edited
# file is parsed again; callers receive a deep copy and may change it freely.
_PARSED: dict[bytes, dict] = {}
_PARSED_MAX = 32


def _read_toml(path: Path) -> dict:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror or exc}") from None
    doc = _PARSED.get(data)
    if doc is None:
        doc = _parse_toml(path, data)
        if len(_PARSED) >= _PARSED_MAX:
            _PARSED.clear()
        _PARSED[data] = doc
    return copy.deepcopy(doc)


def _parse_toml(path: Path, data: bytes) -> dict:
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: not UTF-8 ({exc.reason} at byte {exc.start})") from None
    except (ValueError, RecursionError) as exc:  # TOMLDecodeError, >4300-digit ints, deep nesting
        raise ScenarioError(f"{path}: malformed TOML: {str(exc).splitlines()[0]}") from None


def _is_schedule_path(path: tuple[str, ...]) -> bool:
    f = SCHEMA.get(".".join(path))
    return f is not None and f.kind in SCHEDULE_KINDS


def _merge(base: dict, over: Mapping, path: tuple[str, ...] = ()) -> dict:
    """``over`` merged onto ``base``: tables key by key, lists and schedules replaced whole."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        p = path + (str(k),)
        if k in out and isinstance(out[k], dict) and isinstance(v, Mapping) and not _is_schedule_path(p):
            out[k] = _merge(out[k], v, p)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _with_bases(data: dict, where: Path | None, origin: str, chain: tuple[str, ...]) -> dict:
    """Resolve ``meta.base`` of ``data`` (read from ``origin``) recursively."""
    meta = data.get("meta")
    base = meta.get("base") if isinstance(meta, Mapping) else None
    if base is None:
        return data
    if not isinstance(base, str):
        raise ScenarioError(f"{origin}: meta.base = {_fmt(base)}: must be a string")
    base_path = _locate(base, where, context=f"{origin}: meta.base = {_fmt(base)}: ")
    base_data = _load_file(base_path, chain)
    base_meta = base_data.get("meta")
    if isinstance(base_meta, dict):  # a name and a description belong to the file that states
        base_meta.pop("name", None)  # them (and meta.base is always replaced by this file's own):
        base_meta.pop("description", None)  # a derived well is not the base's well
    return _merge(base_data, data)


def _load_file(path: Path, chain: tuple[str, ...] = ()) -> dict:
    ident = os.path.realpath(path)  # not Path.resolve(): a symlink loop raises RuntimeError there
    if ident in chain:
        loop = " -> ".join(Path(c).name for c in chain + (ident,))
        raise ScenarioError(f"meta.base: cycle of bases: {loop}")
    data = _read_toml(path)
    return _with_bases(data, path.parent, str(path), chain + (ident,))


# ---------------------------------------------------------------------------------------------
# Overrides

_INDEX_RE = re.compile(r"\[(\d+)\]")


def _quote(text: str) -> str:
    """An override as typed, in backticks, on one line."""
    return "`" + text.replace("\n", "\\n").replace("\r", "\\r") + "`"


def _split_key(key: str) -> list[str]:
    key = _INDEX_RE.sub(r".\1", key.strip())
    return key.split(".")


_VALUES: dict[str, Any] = {}  # override text → parsed value (never mutated: set by deep copy)
_VALUES_MAX = 4096


def _parse_value(text: str) -> Any:
    """A TOML value, or the text itself when it is not one."""
    text = text.strip()
    try:
        return _VALUES[text]
    except KeyError:
        pass
    try:
        doc = tomllib.loads(f"v = {text}")
    except (ValueError, RecursionError):  # TOMLDecodeError, >4300-digit ints, deep nesting
        value = text
    else:
        value = doc["v"] if list(doc) == ["v"] else text
    if len(_VALUES) >= _VALUES_MAX:
        _VALUES.clear()
    _VALUES[text] = value
    return value


def _show(parts: list[str]) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if p.isdigit() else (f".{p}" if out else p)
    return out


def _apply_override(raw: dict, parts: list[str], value: Any, label: str) -> str | None:
    """Set ``value`` at ``parts`` in ``raw`` (schema-checked). Returns a problem or None."""

    def bad(msg: str) -> str:
        return f"override {label}: {msg}"

    if any(p == "" for p in parts):
        return bad("malformed key, expected dotted.key=VALUE")
    if parts[:2] == ["meta", "base"]:
        return bad("meta.base cannot be overridden (bases are merged before overrides)")
    node: tuple[str, Any] = ("root", None)
    container: Any = raw
    for i, seg in enumerate(parts):
        last = i == len(parts) - 1
        kind, info = node
        shown = _show(parts[: i + 1])
        index = seg.isdigit()
        # --- the schema node this segment leads to
        if kind == "root":
            if seg not in TABLES:
                return bad(f"unknown key {shown}{_suggest(seg, TABLES)}")
            child = ("table", seg)
        elif kind in ("table", "item"):
            k = f"{info}.{seg}" if kind == "table" else f"{info}[].{seg}"
            if index or k not in SCHEMA:
                names = table_fields(info) if kind == "table" else item_fields(info)
                return bad(f"unknown key {shown}{_suggest(seg, names)}")
            child = ("field", SCHEMA[k])
        elif kind == "field" and info.kind == "table_list" and index:
            child = ("item", info.key)
        elif kind == "field" and info.kind == "stations" and index:
            child = ("station", None)
        elif kind == "field" and info.kind in SCHEDULE_KINDS and seg in (
            ("time", "value", "depth") if info.kind == "time_or_depth_schedule" else ("time", "value")
        ):
            child = ("schedule_axis", None)
        elif kind == "station" and index and int(seg) < 3:
            child = ("leaf", None)
        elif kind == "schedule_axis" and index:
            child = ("leaf", None)
        else:
            return bad(f"unknown key {shown}")
        # --- move through the data
        if index:
            idx = int(seg)
            if not isinstance(container, list):
                return bad(f"{_show(parts[:i])} is not a list")
            if idx >= len(container):
                return bad(f"index {idx} out of range: {_show(parts[:i])} has {len(container)} items")
            if last:
                container[idx] = copy.deepcopy(value)
                return None
            container = container[idx]
        else:
            if not isinstance(container, dict):
                return bad(f"{_show(parts[:i])} is not a table")
            if last:
                container[seg] = copy.deepcopy(value)
                return None
            if seg not in container:
                if child[0] == "field" and isinstance(child[1].default, list):
                    container[seg] = copy.deepcopy(child[1].default)
                elif child[0] == "field":
                    return bad(f"{shown} is not set as a table; set it whole, e.g. "
                               f"{shown}={{time=[0.0], value=[1.0]}}")
                else:
                    container[seg] = {}
            container = container[seg]
        node = child
    return None  # pragma: no cover - loop always returns


def _apply_overrides(raw: dict, overrides: Any) -> list[str]:
    problems: list[str] = []
    if overrides is None:
        return problems
    if isinstance(overrides, str):
        overrides = (overrides,)
    if isinstance(overrides, Mapping):
        items = [(str(k), v, _quote(f"{k}={_fmt(v)}")) for k, v in overrides.items()]
    else:
        items = []
        for text in overrides:
            if not isinstance(text, str) or "=" not in text:
                label = _quote(text) if isinstance(text, str) else _fmt(text)
                problems.append(f"override {label}: malformed, expected dotted.key=VALUE")
                continue
            key, _, val = text.partition("=")
            items.append((key, _parse_value(val), _quote(text)))
    for key, value, label in items:
        problem = _apply_override(raw, _split_key(key), value, label)
        if problem:
            problems.append(problem)
    return problems


# ---------------------------------------------------------------------------------------------
# Validation


def _check_float(key: str, v: Any, f: Field, problems: list[str], what: str = "a number") -> Any:
    if v is None and f.optional:
        return None
    if isinstance(v, (bool, np.bool_)):
        problems.append(f"{key} = {_fmt(v)}: must be {what}, not a boolean")
        return _BAD
    if not _is_number(v):
        problems.append(f"{key} = {_fmt(v)}: must be {what}")
        return _BAD
    try:
        x = float(v)
    except (OverflowError, ValueError):
        problems.append(f"{key} = {_fmt(v)}: must be a finite number")
        return _BAD
    if not math.isfinite(x):
        problems.append(f"{key} = {_fmt(v)}: must be a finite number")
        return _BAD
    if not f.in_bounds(x):
        problems.append(f"{key} = {_fmt(v)}: must be {f.bounds_text()}")
        return _BAD
    return x


def _check_bool(key: str, v: Any, f: Field, problems: list[str]) -> Any:
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    problems.append(f"{key} = {_fmt(v)}: must be true or false")
    return _BAD


def _check_str(key: str, v: Any, f: Field, problems: list[str]) -> Any:
    if v is None and f.optional:
        return None
    if not isinstance(v, str):
        problems.append(f"{key} = {_fmt(v)}: must be a string")
        return _BAD
    if f.choices is not None and v not in f.choices:
        problems.append(f"{key} = {_fmt(v)}: must be one of {', '.join(_fmt(c) for c in f.choices)}"
                        f"{_suggest(v, f.choices)}")
        return _BAD
    return v


def _check_axis(key: str, xs: Any, axis: str, problems: list[str]) -> Any:
    if not isinstance(xs, (list, tuple)):
        problems.append(f"{key} = {_fmt(xs)}: must be a list of numbers")
        return _BAD
    if len(xs) == 0:
        problems.append(f"{key} = []: needs at least one point")
        return _BAD
    out, ok, prev = [], True, None
    nonneg = Field(key, "float", None, "", "", minimum=0.0)
    for i, x in enumerate(xs):
        y = _check_float(f"{key}[{i}]", x, nonneg, problems)
        if y is _BAD:
            ok = False
            continue
        if prev is not None and y < prev:
            problems.append(f"{key}[{i}] = {_fmt(x)}: {axis}s must be non-decreasing "
                            f"(previous {_g(prev)})")
            ok = False
        prev = y
        out.append(y)
    return out if ok else _BAD


def _check_schedule(key: str, v: Any, f: Field, problems: list[str]) -> Any:
    axes = ("time", "depth") if f.kind == "time_or_depth_schedule" else ("time",)
    form = " or ".join(f"{{{a} = [...], value = [...]}}" for a in axes)
    if not isinstance(v, Mapping):
        return _check_float(key, v, f, problems, what=f"a number or a table {form}")
    ok = True
    for k in v:
        if k not in axes + ("value",):
            problems.append(f"{key}.{k}: unknown key (a schedule has {', '.join(axes + ('value',))})")
            ok = False
    given = [a for a in axes if a in v]
    if len(given) != 1 or "value" not in v:
        why = "give either time or depth, not both" if len(given) > 1 else f"must be {form}"
        problems.append(f"{key} = {_fmt(v)}: {why}")
        return _BAD
    axis = given[0]
    xs = _check_axis(f"{key}.{axis}", v[axis], axis, problems)
    vals = v["value"]
    if not isinstance(vals, (list, tuple)):
        problems.append(f"{key}.value = {_fmt(vals)}: must be a list of numbers")
        return _BAD
    ys = [_check_float(f"{key}.value[{i}]", y, f, problems) for i, y in enumerate(vals)]
    if xs is not _BAD and len(xs) != len(vals):
        problems.append(f"{key} = {_fmt(v)}: {axis} and value differ in length "
                        f"({len(xs)} and {len(vals)})")
        ok = False
    if xs is _BAD or any(y is _BAD or y is None for y in ys) or not ok:
        return _BAD
    return {axis: xs, "value": ys}


_MD = Field("md", "float", None, "m", "")
_INC = Field("inclination", "float", None, "deg", "", minimum=0.0, maximum=180.0)
_AZI = Field("azimuth", "float", None, "deg", "", minimum=0.0, exclusive_maximum=360.0)


def _check_stations(key: str, v: Any, f: Field, problems: list[str]) -> Any:
    shape = "[md_m, inclination_deg, azimuth_deg]"
    if not isinstance(v, (list, tuple)) or len(v) == 0:
        problems.append(f"{key} = {_fmt(v)}: must be a non-empty list of {shape}")
        return _BAD
    out, ok, prev = [], True, None
    for i, st in enumerate(v):
        k = f"{key}[{i}]"
        if not isinstance(st, (list, tuple)) or len(st) != 3:
            problems.append(f"{k} = {_fmt(st)}: must be {shape}")
            ok = False
            continue
        md = _check_float(f"{k}[0]", st[0], _MD, problems)
        inc = _check_float(f"{k}[1]", st[1], _INC, problems, what="a number (degrees)")
        az = _check_float(f"{k}[2]", st[2], _AZI, problems, what="a number (degrees)")
        if md is not _BAD:
            if i == 0 and md != 0.0:
                problems.append(f"{k}[0] = {_fmt(st[0])}: the first station must be at measured depth 0")
                ok = False
            elif prev is not None and md <= prev:
                problems.append(f"{k}[0] = {_fmt(st[0])}: measured depth must increase "
                                f"(previous station {_g(prev)})")
                ok = False
            prev = md
        if _BAD in (md, inc, az):
            ok = False
            continue
        out.append([md, inc, az])
    return out if ok else _BAD


def _check_table_list(key: str, v: Any, f: Field, problems: list[str]) -> Any:
    table = f.key.rsplit(".", 1)[0]
    if not isinstance(v, (list, tuple)):
        problems.append(f"{key} = {_fmt(v)}: must be a list of tables ([[{f.key}]] in TOML)")
        return _BAD
    if len(v) == 0:
        problems.append(f"{key} = []: must have at least one section")
        return _BAD
    fields = item_fields(f.key)
    out = []
    for i, item in enumerate(v):
        k = f"{key}[{i}]"
        if not isinstance(item, Mapping):
            problems.append(f"{k} = {_fmt(item)}: must be a table")
            out.append(_BAD)
            continue
        for name in item:
            if name not in fields:
                problems.append(f"{k}.{name}: unknown key{_suggest(str(name), fields)}")
        sec = {}
        for name, fld in fields.items():
            if name in item:
                sec[name] = _check(f"{k}.{name}", item[name], fld, problems)
            elif fld.required:
                problems.append(f"{k}.{name}: missing (required in each {table} section)")
                sec[name] = _BAD
            elif name == "name":
                sec[name] = f"section {i}"
            else:
                sec[name] = copy.deepcopy(fld.default)
        out.append(sec)
    return out


def _check(key: str, v: Any, f: Field, problems: list[str]) -> Any:
    if f.kind == "float":
        return _check_float(key, v, f, problems)
    if f.kind == "bool":
        return _check_bool(key, v, f, problems)
    if f.kind == "str":
        return _check_str(key, v, f, problems)
    if f.kind in SCHEDULE_KINDS:
        return _check_schedule(key, v, f, problems)
    if f.kind == "stations":
        return _check_stations(key, v, f, problems)
    if f.kind == "table_list":
        return _check_table_list(key, v, f, problems)
    raise AssertionError(f.kind)  # pragma: no cover


def _valid(*xs: Any) -> bool:
    return all(x is not _BAD for x in xs)


def _cross_checks(sc: dict, problems: list[str]) -> None:
    strings = sc["string"]["sections"]
    holes = sc["hole"]["sections"]
    strings = strings if isinstance(strings, list) else []
    holes = holes if isinstance(holes, list) else []

    # inner < outer diameter
    for i, s in enumerate(strings):
        if s is _BAD:
            continue
        od, idia = s["outer_diameter"], s["inner_diameter"]
        if _valid(od, idia) and idia >= od:
            problems.append(f"string.sections[{i}].inner_diameter = {_g(idia)}: must be smaller than "
                            f"outer_diameter {_g(od)}")

    # hole depths strictly increasing
    depths_ok = bool(holes) and all(h is not _BAD and h["depth"] is not _BAD for h in holes)
    prev = None
    for j, h in enumerate(holes):
        if h is _BAD or h["depth"] is _BAD:
            prev = None
            continue
        if prev is not None and h["depth"] <= prev:
            problems.append(f"hole.sections[{j}].depth = {_g(h['depth'])}: must be greater than the "
                            f"previous section's depth {_g(prev)}")
            depths_ok = False
        prev = h["depth"]

    # a drive with a speed loop holds ω_g at steady state only through its integral term
    td = sc["top_drive"]
    if td["mode"] in ("pi", "impedance") and _valid(td["ki"]) and td["ki"] == 0.0:
        problems.append(f"top_drive.ki = 0: must be > 0 with top_drive.mode = {_fmt(td['mode'])} "
                        f"(without the integral term the drive holds no steady speed at ω_g)")

    lengths_ok = bool(strings) and all(s is not _BAD and s["length"] is not _BAD for s in strings)
    if not (lengths_ok and depths_ok):
        return

    # the string fits in the hole
    total = math.fsum(s["length"] for s in strings)
    bottom = holes[-1]["depth"]
    if total > bottom * (1.0 + 1e-12):
        problems.append(f"string.sections: total length {_g(total)} m exceeds the hole depth "
                        f"{_g(bottom)} m (hole.sections[{len(holes) - 1}].depth)")

    # the hole is wider than the string wherever they overlap
    top = 0.0
    for i, s in enumerate(strings):
        a, b = top, top + s["length"]
        top = b
        od = s["outer_diameter"]
        if od is _BAD:
            continue
        c = 0.0
        for j, h in enumerate(holes):
            d = h["depth"]
            lo, hi = max(a, c), min(b, d)
            if lo < hi and h["diameter"] is not _BAD and h["diameter"] <= od:
                problems.append(
                    f"hole.sections[{j}].diameter = {_g(h['diameter'])}: not wider than "
                    f"string.sections[{i}].outer_diameter = {_g(od)} where they overlap "
                    f"(md {lo:g}–{hi:g} m)")
            c = d


def _validate(raw: Any) -> tuple[dict, list[str]]:
    problems: list[str] = []
    if not isinstance(raw, Mapping):
        return {}, [f"scenario = {_fmt(raw)}: must be a table"]
    for top in raw:
        if top not in TABLES:
            problems.append(f"{top}: unknown key{_suggest(str(top), TABLES)}")
    sc: dict = {}
    for table in TABLES:
        tv = raw.get(table, {})
        if not isinstance(tv, Mapping):
            problems.append(f"{table} = {_fmt(tv)}: must be a table")
            tv = {}
        fields = table_fields(table)
        for k in tv:
            if k not in fields:
                problems.append(f"{table}.{k}: unknown key{_suggest(str(k), fields)}")
        sub = {}
        for name, f in fields.items():
            key = f"{table}.{name}"
            sub[name] = _check(key, tv[name], f, problems) if name in tv else copy.deepcopy(f.default)
        sc[table] = sub
    _cross_checks(sc, problems)
    return sc, problems


# ---------------------------------------------------------------------------------------------
# Public API


def load_scenario(
    name_or_path: str | os.PathLike | Mapping,
    overrides: Iterable[str] | Mapping[str, Any] | str | None = (),
) -> dict:
    """Load, merge, override and validate a scenario.

    ``name_or_path``: a shipped name (see :func:`shipped_scenarios`), a path to a TOML file, or an
    in-memory mapping with the same structure (its ``meta.base`` is resolved relative to the
    working directory). ``overrides``: strings ``"dotted.key=VALUE"`` (VALUE parsed as TOML, else a
    bare string; list items by index, ``string.sections.1.length=120``), or a mapping
    ``{"dotted.key": python_value}``. Applied after the bases are merged, before validation.

    Returns a nested dict with every schema key present. Raises :class:`ScenarioError` listing every
    problem.
    """
    if isinstance(name_or_path, Mapping):
        raw = _with_bases(copy.deepcopy(dict(name_or_path)), Path.cwd(), "<scenario>", ())
        stem = "scenario"
    else:
        path = _locate(name_or_path, None)
        raw = _load_file(path)
        stem = path.stem
    problems = _apply_overrides(raw, overrides)
    sc, more = _validate(raw)
    problems += more
    if problems:
        raise ScenarioError(problems)
    meta = sc["meta"]
    if meta["name"] is None:
        meta["name"] = stem
    if not meta["description"] and meta["base"] is not None:
        meta["description"] = f"{meta['name']} (from {meta['base']})"
    return sc


def schedule_arrays(value: Any) -> tuple[np.ndarray, np.ndarray, str]:
    """``(keys, values, kind)`` of a schedule value: float64 arrays and ``"time"`` or ``"depth"``.

    A number ``c`` gives ``([0.0], [c], "time")``. A table gives its axis and values as they are
    (non-decreasing keys; a repeated key is a jump, the later value holding from that key on).
    """
    if _is_number(value):
        return np.array([0.0]), np.array([float(value)]), "time"
    if isinstance(value, Mapping):
        axes = [a for a in ("time", "depth") if a in value]
        if len(axes) == 1 and "value" in value:
            kind = axes[0]
            try:
                keys = np.array(value[kind], dtype=np.float64)
                vals = np.array(value["value"], dtype=np.float64)
            except (TypeError, ValueError):
                keys = vals = None
            if keys is not None and keys.ndim == 1 and keys.shape == vals.shape and keys.size:
                return keys, vals, kind
    raise ScenarioError(f"schedule = {_fmt(value)}: must be a number or a table "
                        "{time = [...], value = [...]} / {depth = [...], value = [...]} of equal "
                        "non-empty lengths")


def scenario_value(sc: Mapping, key: str) -> Any:
    """Value at a dotted key of a loaded scenario (``bit.wob_initial``, ``string.sections.1.length``
    or ``string.sections[1].length``). Raises ``KeyError`` naming the key when absent."""
    node: Any = sc
    for seg in _split_key(key):
        if isinstance(node, Mapping) and seg in node:
            node = node[seg]
        elif isinstance(node, list) and seg.isdigit() and int(seg) < len(node):
            node = node[int(seg)]
        else:
            raise KeyError(f"{key}: not in the scenario")
    return node
