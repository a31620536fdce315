"""The table of every scenario key: its kind, default, unit, description and allowed range.

Keys are dotted paths (``bit.wob_initial``). The fields of a list of tables are keyed with ``[]``
after the list key (``string.sections[].length``). SI units throughout unless the unit says
otherwise; the defaults are the values of Tables 1–2 of Tikhonov et al. (2019).

Kinds
-----
``float``
    A finite real number (an int is accepted; a bool or a string is not). NaN and ±inf are refused.
``bool``, ``str``
    TOML boolean / string. A ``str`` field with ``choices`` must be one of them.
``time_schedule``
    A number (constant in time) or a table ``{time = [...], value = [...]}``: times non-decreasing,
    starting at ≥ 0, the two arrays of the same length ≥ 1; a repeated time is a jump. The range of
    the field applies to every value.
``time_or_depth_schedule``
    As ``time_schedule``, or a table ``{depth = [...], value = [...]}`` keyed by measured depth of
    the bit (depths non-decreasing, ≥ 0).
``table_list``
    A list (TOML array of tables) of at least one table; the fields of an item are the keys
    ``<key>[].<field>``.
``stations``
    A survey: a list of ``[md_m, inclination_deg, azimuth_deg]`` triples.

A ``Field`` with ``required=True`` (only fields of list items) has no default and must be given. A
``float`` field whose default is ``None`` and which is not required is optional: absent means
``None`` in the loaded scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = [
    "Field",
    "SCHEMA",
    "TABLES",
    "SCALAR_KINDS",
    "SCHEDULE_KINDS",
    "PAPER_STRING_SECTIONS",
    "PAPER_HOLE_SECTIONS",
]

SCALAR_KINDS = frozenset({"float", "bool", "str"})
SCHEDULE_KINDS = frozenset({"time_schedule", "time_or_depth_schedule"})
KINDS = SCALAR_KINDS | SCHEDULE_KINDS | {"table_list", "stations"}


def _num(x: float) -> str:
    """Short text of a bound: 0 not 0.0, 1e-05 as is."""
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(float(x))


@dataclass(frozen=True)
class Field:
    """One scenario key.

    ``minimum``/``maximum`` are inclusive bounds, ``exclusive_minimum``/``exclusive_maximum``
    strict ones (JSON-Schema style: each is a number or ``None``).
    """

    key: str
    kind: str
    default: Any
    unit: str
    description: str
    minimum: float | None = None
    exclusive_minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    exclusive_maximum: float | None = None
    required: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"{self.key}: unknown kind {self.kind!r}")

    @property
    def optional(self) -> bool:
        """True when the key may be absent and then is ``None``."""
        return not self.required and self.default is None

    def bounds_text(self) -> str:
        """The numeric range as text, e.g. ``> 0``, ``in (0, 1]``, ``""`` when unbounded."""
        lo, lo_open = (self.exclusive_minimum, True) if self.exclusive_minimum is not None else (
            self.minimum, False)
        hi, hi_open = (self.exclusive_maximum, True) if self.exclusive_maximum is not None else (
            self.maximum, False)
        if lo is not None and hi is not None:
            return f"in {'(' if lo_open else '['}{_num(lo)}, {_num(hi)}{')' if hi_open else ']'}"
        if lo is not None:
            return f"{'>' if lo_open else '>='} {_num(lo)}"
        if hi is not None:
            return f"{'<' if hi_open else '<='} {_num(hi)}"
        return ""

    def in_bounds(self, x: float) -> bool:
        """Whether a finite number satisfies the range."""
        if self.minimum is not None and not x >= self.minimum:
            return False
        if self.exclusive_minimum is not None and not x > self.exclusive_minimum:
            return False
        if self.maximum is not None and not x <= self.maximum:
            return False
        if self.exclusive_maximum is not None and not x < self.exclusive_maximum:
            return False
        return math.isfinite(x)


# ---------------------------------------------------------------------------------------------
# The paper's string and hole (Table 1).
PAPER_STRING_SECTIONS = [
    {"name": "drill pipe", "length": 2000.0, "outer_diameter": 0.127, "inner_diameter": 0.107},
    {"name": "BHA", "length": 110.0, "outer_diameter": 0.165, "inner_diameter": 0.076},
]
PAPER_HOLE_SECTIONS = [
    {"name": "casing", "depth": 1600.0, "diameter": 0.225, "friction_factor": 0.27,
     "cased": True, "wall_shear_modulus": 8e9},
    {"name": "open hole", "depth": 2110.0, "diameter": 0.2159, "friction_factor": 0.4,
     "cased": False, "wall_shear_modulus": 8e9},
]

_FIELDS: list[Field] = [
    # --- meta -----------------------------------------------------------------------------
    Field("meta.name", "str", None, "",
          "Scenario name. Default: the file stem (the shipped name). Not inherited from a base."),
    Field("meta.description", "str", "", "",
          "Free text: what the scenario is. Not inherited: a scenario with a base and no "
          "description of its own is described as \"NAME (from BASE)\"."),
    Field("meta.base", "str", None, "",
          "Scenario this one is based on: a shipped scenario name (e.g. \"paper\") or a path to a "
          "TOML file, relative to this file (a value ending in .toml or containing a path "
          "separator is a path). This file then lists only differences, merged recursively onto "
          "the base (tables merge key by key; lists and schedules are replaced whole). Chains "
          "are allowed, cycles are an error. Not inherited."),
    # --- string -----------------------------------------------------------------------------
    Field("string.sections", "table_list", PAPER_STRING_SECTIONS, "",
          "Drill-string sections ordered from the surface to the bit."),
    Field("string.sections[].name", "str", None, "",
          "Section name (default \"section <index>\")."),
    Field("string.sections[].length", "float", None, "m", "Section length.",
          exclusive_minimum=0.0, required=True),
    Field("string.sections[].outer_diameter", "float", None, "m", "Outer diameter of the pipe.",
          exclusive_minimum=0.0, required=True),
    Field("string.sections[].inner_diameter", "float", None, "m",
          "Inner diameter of the pipe; smaller than outer_diameter.",
          exclusive_minimum=0.0, required=True),
    # --- hole ---------------------------------------------------------------------------------
    Field("hole.sections", "table_list", PAPER_HOLE_SECTIONS, "",
          "Borehole sections ordered from the top to the bottom. The hole must be at least as "
          "deep as the string is long and wider than the string wherever they overlap."),
    Field("hole.sections[].name", "str", None, "", "Section name (default \"section <index>\")."),
    Field("hole.sections[].depth", "float", None, "m",
          "Measured depth of the bottom of the section (strictly increasing from section to "
          "section; the section starts at the previous one's depth, the first at 0).",
          exclusive_minimum=0.0, required=True),
    Field("hole.sections[].diameter", "float", None, "m", "Hole (or casing inner) diameter.",
          exclusive_minimum=0.0, required=True),
    Field("hole.sections[].friction_factor", "float", None, "1",
          "Coulomb friction factor string–wall (the same axially and circumferentially).",
          minimum=0.0, required=True),
    Field("hole.sections[].cased", "bool", False, "", "Whether the section is cased."),
    Field("hole.sections[].wall_shear_modulus", "float", 8e9, "Pa",
          "Shear modulus of the borehole wall: its elastic stiffness, which sets how the annulus "
          "area grows with pressure.", exclusive_minimum=0.0),
    # --- trajectory -------------------------------------------------------------------------
    Field("trajectory.stations", "stations", [[0.0, 0.0, 0.0]], "m, deg, deg",
          "Survey stations [measured depth m, inclination deg, azimuth deg] — angles in DEGREES, "
          "the drilling convention (converted to radians by the model). The first station is at "
          "md 0, md strictly increasing, inclination in [0, 180], azimuth in [0, 360). Beyond the "
          "last station the hole keeps the last attitude. Default: vertical."),
    # --- mud ----------------------------------------------------------------------------------
    Field("mud.density", "float", 1377.0, "kg/m^3", "Mud density at the reference pressure.",
          exclusive_minimum=0.0),
    Field("mud.sound_speed", "float", 1400.0, "m/s", "Speed of sound in the mud.",
          exclusive_minimum=0.0),
    Field("mud.yield_stress", "float", 0.8, "Pa", "Herschel–Bulkley yield stress.", minimum=0.0),
    Field("mud.consistency", "float", 0.3, "Pa*s^n", "Herschel–Bulkley consistency index K.",
          exclusive_minimum=0.0),
    Field("mud.flow_index", "float", 0.6, "1", "Herschel–Bulkley flow-behaviour index n.",
          exclusive_minimum=0.0, maximum=2.0),
    Field("mud.reference_pressure", "float", 0.0, "Pa",
          "Gauge pressure P0 of the equation of state (where the density is mud.density)."),
    # --- steel --------------------------------------------------------------------------------
    Field("steel.density", "float", 7850.0, "kg/m^3", "Density of the string steel.",
          exclusive_minimum=0.0),
    Field("steel.youngs_modulus", "float", 2.1e11, "Pa", "Young's modulus of the steel.",
          exclusive_minimum=0.0),
    Field("steel.poisson_ratio", "float", 0.3, "1", "Poisson's ratio of the steel.",
          minimum=0.0, exclusive_maximum=0.5),
    # --- pdm ----------------------------------------------------------------------------------
    Field("pdm.rated_flow", "float", 0.025, "m^3/s", "Rated flow rate of the motor.",
          exclusive_minimum=0.0),
    Field("pdm.idle_speed", "float", 20.94, "rad/s",
          "Idle (no-load) rotor speed relative to the stator at the rated flow.",
          exclusive_minimum=0.0),
    Field("pdm.stall_torque", "float", 5700.0, "N*m", "Stall torque at the rated flow.",
          exclusive_minimum=0.0),
    Field("pdm.nonlinearity", "float", 2.0, "1", "Shape exponent beta of the characteristic.",
          exclusive_minimum=0.0),
    Field("pdm.rotor_inertia", "float", 0.615, "kg*m^2", "Moment of inertia of the rotor.",
          minimum=0.0),
    Field("pdm.drag_coefficient", "float", 1e5, "1/(m*s)", "Drag coefficient xi_d of the motor.",
          minimum=0.0),
    Field("pdm.pressure_slope", "float", None, "Pa/(N*m)",
          "Pressure-drop slope k_p of the motor. Optional: absent means None, the ideal motor "
          "2*pi/V = idle_speed/rated_flow.", minimum=0.0),
    # --- bit ----------------------------------------------------------------------------------
    Field("bit.diameter", "float", 0.2159, "m", "Bit diameter.", exclusive_minimum=0.0),
    Field("bit.nozzle_area", "float", 500e-6, "m^2", "Total flow area of the nozzles.",
          exclusive_minimum=0.0),
    Field("bit.discharge_coefficient", "float", 0.95, "1", "Nozzle discharge coefficient.",
          exclusive_minimum=0.0, maximum=1.0),
    Field("bit.wob_initial", "float", 37e3, "N", "Initial (steady-state) weight on bit.",
          exclusive_minimum=0.0),
    Field("bit.wear_flat_width", "float", 0.0, "m", "Wear-flat width of the cutters (0: sharp).",
          minimum=0.0),
    Field("bit.cutting_ratio", "float", 0.7, "1", "Cutting ratio zeta of the PDC bit model.",
          exclusive_minimum=0.0),
    Field("bit.contact_slope", "float", 5.0, "1", "Contact slope kappa of the bit model.",
          exclusive_minimum=0.0),
    Field("bit.wear_friction", "float", 0.6, "1", "Friction coefficient mu at the wear flats.",
          minimum=0.0),
    Field("bit.orientation_constant", "float", 1.0, "1",
          "Orientation constant gamma of the cutters.", exclusive_minimum=0.0),
    # --- formation --------------------------------------------------------------------------
    Field("formation.intrinsic_energy", "time_or_depth_schedule", 120e6, "Pa",
          "Intrinsic specific energy e of the rock: a number, a schedule in time "
          "{time = [...], value = [...]} or in bit depth {depth = [...], value = [...]}.",
          exclusive_minimum=0.0),
    # --- drawworks --------------------------------------------------------------------------
    Field("drawworks.drum_inertia", "float", 600.0, "kg*m^2", "Drum moment of inertia J_w.",
          exclusive_minimum=0.0),
    Field("drawworks.drum_radius", "float", 0.325, "m", "Drum radius r_w.",
          exclusive_minimum=0.0),
    Field("drawworks.brake_time_constant", "float", 2.0, "s", "Brake time constant T_w.",
          exclusive_minimum=0.0),
    Field("drawworks.block_torque", "float", 0.0, "N*m", "Block torque B_a."),
    # --- surface ------------------------------------------------------------------------------
    Field("surface.pump_rate", "time_schedule", 0.025, "m^3/s",
          "Pump rate: volumetric rate at the standpipe, Q_g = A_i(0) v_i(0). Number or "
          "{time = [...], value = [...]}.", minimum=0.0),
    Field("surface.back_pressure", "time_schedule", 0.0, "Pa",
          "Back pressure (gauge) at the annulus outlet. Number or schedule.", minimum=0.0),
    Field("surface.rotary_speed", "time_schedule", 12.0, "rad/s",
          "Top-drive (rotary table) speed. Number or schedule."),
    Field("surface.control_torque_offset", "time_schedule", 0.0, "N*m",
          "Drawworks control torque B_wg as a change from the steady-state brake torque. "
          "Number or schedule."),
    # --- top drive (MODEL.md §12) -----------------------------------------------------------
    # Defaults: a heavy drive (J_td 1000 kg·m², T_max 50 kN·m) with a stiff speed loop
    # (k_p 1e5 N·m·s/rad, about 300 Z_t of the drill pipe; k_i 1e6 N·m/rad), no torque lag, the
    # surface torque filtered below 0.02 Hz (τ_f ≈ 8 s, under the 0.3 Hz first torsional mode).
    Field("top_drive.mode", "str", "prescribed", "",
          "What sets the top speed ω(0): \"prescribed\" (ω(0) = surface.rotary_speed, the rigid "
          "rotary table), \"pi\" (the drive's PI speed loop on ω_g) or \"impedance\" (the PI "
          "loop on ω_ref = ω_g − (T_s − T̄_s)/Z_t: the top absorbs torsional waves).",
          choices=("prescribed", "pi", "impedance")),
    Field("top_drive.inertia", "float", 1000.0, "kg*m^2",
          "Moment of inertia J_td of motor, gearbox and quill referred to the string.",
          exclusive_minimum=0.0),
    Field("top_drive.kp", "float", 1e5, "N*m*s/rad", "Proportional gain k_p of the speed loop.",
          minimum=0.0),
    Field("top_drive.ki", "float", 1e6, "N*m/rad",
          "Integral gain k_i of the speed loop; > 0 in the pi and impedance modes (the steady "
          "speed is ω_g).", minimum=0.0),
    Field("top_drive.torque_limit", "float", 50e3, "N*m",
          "Motor torque limit T_max (|T_cmd| ≤ T_max, the integrator held at the limit); above "
          "the steady surface torque.", exclusive_minimum=0.0),
    Field("top_drive.torque_lag", "float", 0.0, "s",
          "Time constant τ_m of the motor torque following the command (0: none).", minimum=0.0),
    Field("top_drive.filter_corner_frequency", "float", 0.02, "Hz",
          "Corner frequency f_c of the surface-torque low-pass T̄_s of the impedance mode "
          "(τ_f = 1/(2π f_c)).", exclusive_minimum=0.0),
    Field("top_drive.impedance_scale", "float", 1.0, "1",
          "The impedance mode's Z_t as a multiple of the top pipe cell's I_p sqrt(ρ G).",
          exclusive_minimum=0.0),
    # --- autodriller (MODEL.md §12) ---------------------------------------------------------
    # Defaults: gains that give the wob and differential_pressure modes the same loop crossover and
    # the rop mode what the string's top lets it have (physics.autodriller), a 0.1 s sample,
    # ΔB_max 20 kN·m (≈ 60 kN of hook load at r_w = 0.325 m), 5 kN·m/s.
    Field("autodriller.mode", "str", "off", "",
          "What the autodriller holds by setting the drawworks control torque: \"off\" (the "
          "surface.control_torque_offset schedule alone), \"wob\" (the WOB estimated at the "
          "surface, off-bottom hook load minus hook load), \"differential_pressure\" (standpipe "
          "pressure minus its off-bottom value) or \"rop\" (the block speed).",
          choices=("off", "wob", "differential_pressure", "rop")),
    Field("autodriller.set_point", "time_schedule", None, "N | Pa | m/s",
          "Set point y_set(t) in the mode's unit (wob N, differential_pressure Pa, rop m/s): a "
          "number or {time = [...], value = [...]}. Optional: absent means the steady state's "
          "own value (the autodriller holds the operating point it starts from).", minimum=0.0),
    # each mode its own gains, as a rig's autodriller keeps them (units: N·m per unit of y, per y·s)
    Field("autodriller.wob_kp", "float", 0.1, "m",
          "Proportional gain k_p of the wob mode (N·m of control torque per N of WOB error).", minimum=0.0),
    Field("autodriller.wob_ki", "float", 0.1, "m/s", "Integral gain k_i of the wob mode.", minimum=0.0),
    Field("autodriller.differential_pressure_kp", "float", 1.5e-3, "m^3",
          "Proportional gain k_p of the differential_pressure mode (N·m per Pa).", minimum=0.0),
    Field("autodriller.differential_pressure_ki", "float", 1.5e-3, "m^3/s",
          "Integral gain k_i of the differential_pressure mode.", minimum=0.0),
    Field("autodriller.rop_kp", "float", 2e4, "N*s",
          "Proportional gain k_p of the rop mode (N·m per m/s of block-speed error).", minimum=0.0),
    Field("autodriller.rop_ki", "float", 5e4, "N", "Integral gain k_i of the rop mode.", minimum=0.0),
    Field("autodriller.sample_period", "float", 0.1, "s",
          "Sample period Δt_c of the digital controller (the output holds between samples).",
          exclusive_minimum=0.0),
    Field("autodriller.output_limit", "float", 20e3, "N*m",
          "Limit ΔB_max of the control torque offset the autodriller adds (|ΔB_wg| ≤ ΔB_max).",
          exclusive_minimum=0.0),
    Field("autodriller.rate_limit", "float", 5e3, "N*m/s",
          "Rate limit r_max of the offset (per sample at most r_max Δt_c).", exclusive_minimum=0.0),
    Field("autodriller.off_bottom_hook_load", "float", None, "N",
          "Off-bottom hook load T_hook,off of the wob mode. Optional: absent means the steady "
          "state with the bit just off bottom at the same pump rate.", exclusive_minimum=0.0),
    Field("autodriller.off_bottom_standpipe_pressure", "float", None, "Pa",
          "Off-bottom standpipe pressure P_i,off(0) of the differential_pressure mode. Optional: "
          "absent means the steady state with the bit just off bottom at the same pump rate.",
          minimum=0.0),
    # --- numerics -------------------------------------------------------------------------
    Field("numerics.cell_length", "float", 10.0, "m", "Target length of a finite-volume cell.",
          exclusive_minimum=0.0),
    Field("numerics.courant", "float", 0.9, "1", "Courant number of the explicit scheme.",
          exclusive_minimum=0.0, maximum=1.0),
    Field("numerics.t_end", "float", 60.0, "s", "Simulated time.", exclusive_minimum=0.0),
    Field("numerics.output_interval", "float", 0.01, "s", "Interval between output samples.",
          exclusive_minimum=0.0),
    Field("numerics.elastic_areas", "bool", True, "",
          "Whether pipe and annulus areas vary elastically with pressure."),
    Field("numerics.reconstruction", "str", "muscl", "", "Spatial reconstruction.",
          choices=("muscl", "first_order")),
    Field("numerics.limiter", "str", "mc", "", "Slope limiter of the MUSCL reconstruction.",
          choices=("mc", "minmod", "superbee", "vanleer")),
    Field("numerics.friction", "str", "exact", "",
          "Herschel–Bulkley friction law of the solver and its steady state: exact (API RP 13D's "
          "blended Fanning factor, evaluated per cell) or table (the laminar ratio f Re_G/16 "
          "tabulated once per mud against ln Re_G, cubic Hermite; relative error of the loss "
          "≤ 1e-6, faster).",
          choices=("exact", "table")),
    Field("numerics.gravity", "float", 9.81, "m/s^2", "Gravitational acceleration.",
          minimum=0.0),
]

SCHEMA: dict[str, Field] = {f.key: f for f in _FIELDS}

#: Top-level tables in order.
TABLES: tuple[str, ...] = tuple(dict.fromkeys(k.split(".", 1)[0] for k in SCHEMA))


def table_fields(table: str) -> dict[str, Field]:
    """Fields directly under a top-level table, by their last name."""
    out = {}
    for key, f in SCHEMA.items():
        head, _, rest = key.partition(".")
        if head == table and "[]" not in rest:
            out[rest] = f
    return out


def item_fields(list_key: str) -> dict[str, Field]:
    """Fields of an item of a ``table_list`` key, by name."""
    prefix = list_key + "[]."
    return {k[len(prefix):]: f for k, f in SCHEMA.items() if k.startswith(prefix)}
