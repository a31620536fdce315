"""Co-simulation units: each subsystem of MODEL.md §1 as a step-wise object with named inputs,
outputs and parameters (SI), holding no physics of its own — every law is the shared solver's.

A unit is what an FMU slave wraps (fmu_src/) and what the coordinator exchanges values between.
Its variables are declared once, in VARIABLES tables (name, causality, unit, description,
bounds); the FMU build reads the same tables for the modelDescription.

Coupling design (docs/cosimulation.md): the string exposes, at each end, the characteristic
invariants its waves carry to the boundary and its impedances; the partner units solve their
laws against them (exactly the relation the monolithic closure solves) and return velocities —
drum speed, mass flux through the motor, bit velocity, stator speed — from which the string
rebuilds the boundary forces against its own current waves in every stage. The motor sees the
bit's torque and the nozzle's loss through linearisations (value and slope) the bit unit
supplies, so the stiff rotor–bit loop is solved implicitly inside the motor unit.

Each partner steps with the solver's two Heun stages, and every crossing value exists once per
stage (PREDICTED, PREDICTOR below): given the string's waves at its predicted state, a step of
the four units at the solver step is a step of the monolithic scheme.
"""

import math
import operator
from dataclasses import dataclass

import numpy as np

from drillsim.cosim import MAX_SOLVER_STEPS, step_refusal, step_split
from drillsim.cosim.stages import (
    BIT_INPUTS, BIT_LINEARISATION, BIT_OUTPUTS, DRAWWORKS_INPUTS, DRAWWORKS_LAW, DRAWWORKS_NEXT, DRAWWORKS_OUTPUTS,
    PDM_CONTEXT, PDM_INPUTS, PDM_NEXT, PDM_NEXT_FOR_BIT, PDM_NEXT_FOR_STRING, PDM_OUTPUTS, PDM_STRING_LAWS,
    STRING_ANNULUS_DENSITY, STRING_BOTTOM, STRING_ENDS, STRING_PUBLISHED, STRING_READINGS, STRING_TOP,
    TOP_DRIVE_INPUTS, TOP_DRIVE_OUTPUTS, bit_linearisation,
    bit_step, drawworks_step, pdm_step, publish_string_ends, rock_energy, top_drive_step,
)
from drillsim.monolithic import Simulation
from drillsim.results import RPM
from drillsim.scenario import ScenarioError, load_scenario
from drillsim.solver import heun
from drillsim.solver import layout as L
from drillsim.solver.boundary import rotor_speed_torque_slope
from drillsim.solver.model import CourantError
from drillsim.solver.ports import TopTorsionLaw, string_alone_ports
from drillsim.solver.layout import S_BWG
from drillsim.solver.stepper import boundary_contexts, schedule_value
from drillsim.steady import SteadyStateError, steady_state


class UnitError(ValueError):
    """A refused value or call; the message names the variable and the value."""


@dataclass(frozen=True)
class Var:
    name: str
    causality: str          # "parameter" | "input" | "output"
    unit: str               # SI unit name (declared in build_fmu's UnitDefinitions)
    description: str
    kind: str = "real"      # "real" | "integer" | "bool" | "string"
    minimum: float | None = None
    maximum: float | None = None

    def refusal(self, value):
        """Why a real value cannot be taken (None if it can): not finite, or out of bounds."""
        if not math.isfinite(value):
            return f"{self.name} = {value!r}: not a finite number"
        if self.minimum is not None and value < self.minimum:
            return f"{self.name} = {value!r}: below its minimum {self.minimum}"
        if self.maximum is not None and value > self.maximum:
            return f"{self.name} = {value!r}: above its maximum {self.maximum}"
        return None


# Every variable that crosses between units, declared once: the same name, unit and meaning
# on both ends of a connection (docs/fmus.md).
PORTS = {
    "annulus_impedance": dict(unit="m2/(kg.s)", description="Annulus flow impedance at the bit z_o", minimum=0.0),
    "annulus_invariant": dict(unit="m2/s2", description="Right-going annulus invariant at the bit R_o + z_o W_o"),
    "axial_impedance": dict(unit="N.s/m", description="Axial impedance at the bit Z = m0 c_a", minimum=0.0),
    "axial_invariant": dict(unit="N", description="Right-going axial invariant at the bit T_e − Z u"),
    "bit_annulus_area": dict(unit="m2", description="Annulus area at the bit A_o(L)", minimum=0.0),
    "bit_bore_area": dict(unit="m2", description="Bore area at the bit A_i(L)", minimum=0.0),
    "bit_on_bottom": dict(unit="1", description="1 when the bit is in contact", minimum=0.0, maximum=1.0),
    "bit_pipe_density": dict(unit="kg/m3", description="Mud density in the pipe's last cell", minimum=0.0),
    "bit_speed": dict(unit="rad/s", description="Rotor (bit) speed Ω"),
    "bit_speed_next": dict(unit="rad/s", description="Rotor (bit) speed of the step that follows at the torque "
                           "transmitted_torque_next: a point of the motor's law in the bit torque for that step"),
    "bit_speed_torque_slope": dict(unit="1/(N.m.s)", description="dΩ/dB_c of the motor's law for the step that "
                                   "follows (rotor, motor and fluid jump linearised, waves fixed; 0 while stuck)"),
    "bit_torque": dict(unit="N.m", description="TOB at the linearisation point (for the motor)"),
    "bit_torque_slope": dict(unit="N.m.s", description="dB_c/dΩ against the axial characteristic"),
    "bit_torque_speed": dict(unit="rad/s", description="Bit speed of the linearisation point"),
    "bit_torque_invariant": dict(unit="N", description="Axial invariant of the linearisation point"),
    "bit_torque_next": dict(unit="N.m", description="bit_torque at the rock energy of the step that follows "
                            "(what a partner that steps before the bit next uses)"),
    "bit_torque_after_next": dict(unit="N.m", description="bit_torque at the rock energy of the step after the one "
                                  "that follows (what a motor's look-ahead for that step uses)"),
    "bit_torque_time": dict(unit="s", description="Start of the step the bit's laws were made in"),
    "bit_torque_invariant_slope": dict(unit="m", description="dB_c/dC_a at fixed Ω: the TOB's change with the axial invariant"),
    "bit_tvd": dict(unit="m", description="True vertical depth of the bit"),
    "bit_velocity": dict(unit="m/s", description="Axial velocity of the bit u(L)"),
    "bit_velocity_invariant": dict(unit="N", description="Axial invariant the bit velocity was solved for"),
    "bit_velocity_slope": dict(unit="m/(N.s)", description="d u(L) / d(axial invariant) at fixed bit speed"),
    "motor_density": dict(unit="kg/m3", description="Mud density at the motor inlet ρ_i(L)", minimum=0.0),
    "motor_flow": dict(unit="m3/s", description="Volumetric flow at the motor inlet Q_i(L)"),
    "motor_mass_flow": dict(unit="kg/s", description="Mass flux through motor and bit W"),
    "motor_mass_flow_invariant": dict(unit="m2/s2", description="C_i − C_o the flux was solved for"),
    "motor_mass_flow_slope": dict(unit="kg.s/m2", description="dW / d(C_i − C_o) at the solution"),
    "motor_torque": dict(unit="N.m", description="Motor torque B_m"),
    "motor_time": dict(unit="s", description="Start of the step the motor's outputs were made in"),
    "transmitted_torque_next": dict(unit="N.m", description="Bit torque of the point bit_speed_next"),
    "transmitted_torque": dict(unit="N.m", description="Torque the rotor passes to the bit B_m − J_r (Ω − Ωⁿ)/Δt "
                               "(B_c while it turns, the holding torque while it is stuck)"),
    "nozzle_flow": dict(unit="m3/s", description="Flow of the nozzle linearisation point"),
    "nozzle_pressure_drop": dict(unit="Pa", description="Nozzle loss ΔP_h"),
    "nozzle_slope": dict(unit="Pa.s/m3", description="dΔP_h/dQ", minimum=0.0),
    "pipe_impedance": dict(unit="m2/(kg.s)", description="Pipe flow impedance at the bit z_i = c_eff/m_i", minimum=0.0),
    "pipe_invariant": dict(unit="m2/s2", description="Right-going pipe invariant at the bit R_i + z_i W_i"),
    "stalled": dict(unit="1", description="1 when the bit is stuck (Ω = 0 on bottom)", minimum=0.0, maximum=1.0),
    "stator_speed": dict(unit="rad/s", description="Motor housing speed ω_s from the torsional characteristic"),
    "stator_speed_invariant": dict(unit="N.m", description="Torsional invariant the stator speed was solved for"),
    "stator_speed_slope": dict(unit="1/(N.m.s)", description="d ω_s / d(torsional invariant) at the solution"),
    "surface_velocity": dict(unit="m/s", description="Drum-driven string top velocity u(0) (the SRP)"),
    "surface_velocity_invariant": dict(unit="N", description="Top axial invariant the velocity was solved for"),
    "surface_velocity_slope": dict(unit="m/(N.s)", description="d u(0) / d(top axial invariant) of the implicit drum step"),
    "top_axial_impedance": dict(unit="N.s/m", description="Axial impedance at the top Z = m0 c_a", minimum=0.0),
    "top_axial_invariant": dict(unit="N", description="Left-going axial invariant at the top T_e + Z u"),
    "top_drive_speed": dict(unit="rad/s", description="Top-drive speed ω_td = ω(0) (rigid quill), the string's top speed"),
    "top_drive_speed_invariant": dict(unit="N.m", description="Top torsional invariant the top-drive speed was solved for"),
    "top_drive_speed_slope": dict(unit="1/(N.m.s)",
                                  description="d ω(0) / d(top torsional invariant) of the implicit top-drive stage"),
    "top_torsional_impedance": dict(unit="N.m.s", description="Torsional impedance at the top Z_t = ρ I_p c_t",
                                    minimum=0.0),
    "top_torsional_invariant": dict(unit="N.m", description="Left-going torsional invariant at the top B + Z_t ω"),
    "torsional_impedance": dict(unit="N.m.s", description="Torsional impedance at the bit Z_t = ρ I_p c_t", minimum=0.0),
    "torsional_invariant": dict(unit="N.m", description="Right-going torsional invariant at the bit B − Z_t ω"),
}


# What a partner stepped beside the string (a master that lags its laws a step, Jacobi) hands it
# for the step that follows: the drum and the motor their velocity laws made by taking that
# step's stages from the state reached; the bit its velocity law at that step's rock
# (docs/cosimulation.md).
NEXT_STEP_LAWS = {name: "the motor's law for the step that follows (its stages from the state reached)"
                  for name in PDM_STRING_LAWS}
NEXT_STEP_LAWS.update({name: "the drum's law for the step that follows (its stages from the state reached)"
                       for name in DRAWWORKS_LAW})
NEXT_STEP_LAWS.update({name: "at the rock of the step that follows (the bit stepped beside the motor: at the "
                       "speed where that rock's torque law meets the motor's law)"
                       for name in ("bit_velocity", "bit_velocity_slope")})
for _n, _what in NEXT_STEP_LAWS.items():
    PORTS[_n + "_next"] = dict(PORTS[_n], description=PORTS[_n]["description"] + ", " + _what)

# The stage-exact coupling (docs/cosimulation.md) carries each crossing value of a Heun step
# twice: the string's waves also at its predicted state U¹ (suffix _predicted, what the partners'
# corrector stage solves against), the partners' answers also from their predictor stage (suffix
# _predictor, what closes the string's predictor stage).
PREDICTED = ("top_axial_invariant", "top_axial_impedance", "top_torsional_invariant", "top_torsional_impedance",
             "pipe_invariant", "annulus_invariant",
             "pipe_impedance", "annulus_impedance", "torsional_invariant", "torsional_impedance",
             "bit_bore_area", "bit_annulus_area", "bit_tvd", "bit_pipe_density", "axial_invariant",
             "axial_impedance")
PREDICTOR = ("surface_velocity", "surface_velocity_slope", "surface_velocity_invariant",
             "top_drive_speed", "top_drive_speed_slope", "top_drive_speed_invariant",
             "motor_mass_flow", "motor_mass_flow_slope", "motor_mass_flow_invariant",
             "stator_speed", "stator_speed_slope", "stator_speed_invariant",
             "bit_velocity", "bit_velocity_slope", "bit_velocity_invariant",
             "bit_speed", "transmitted_torque", "stalled", "motor_flow", "motor_density",
             "bit_speed_next", "transmitted_torque_next", "bit_speed_torque_slope",
             *(n + "_next" for n in NEXT_STEP_LAWS),
             "bit_on_bottom", "bit_torque", "bit_torque_slope", "bit_torque_speed",
             "bit_torque_invariant", "bit_torque_invariant_slope", "bit_torque_next", "bit_torque_after_next",
             "bit_torque_time", "nozzle_pressure_drop", "nozzle_slope", "nozzle_flow")
for _n in PREDICTED:
    PORTS[_n + heun.PREDICTED] = dict(PORTS[_n], description=PORTS[_n]["description"]
                                    + ", at the string's predicted state U¹ (Heun corrector stage)")
for _n in PREDICTOR:
    PORTS[_n + heun.PREDICTOR] = dict(PORTS[_n], description=PORTS[_n]["description"]
                                    + ", of the predictor stage (Heun stage 1)")


def _port(name, causality):
    """The declaration of a crossing variable, as an input or an output."""
    return Var(name, causality, **PORTS[name])


def _ports(names, causality, suffix):
    """A group of crossing variables and their stage twins (suffix _predicted or _predictor)."""
    return tuple(_port(n, causality) for n in names) + tuple(_port(n + suffix, causality) for n in names)


# Scenario values a user would change, exposed on every unit (the SSP sets them alike on all,
# so that every unit starts from the same steady state). Names are the scenario's dotted keys.
# A shipped scenario by number, for hosts that pass no String start values (OMSimulator): fixed
# numbers, a new scenario gets the next one.
SCENARIO_NUMBERS = ("paper", "fig9", "fig10", "fig11", "fig12", "fig13", "fig13-autodriller")
_NUMBERED = ", ".join(f"{k} {name}" for k, name in enumerate(SCENARIO_NUMBERS, start=1))

SCENARIO_PARAMETERS = (
    Var("scenario", "parameter", "", "Shipped scenario name or path to a scenario TOML file", "string"),
    Var("scenario_number", "parameter", "", "The shipped scenario by number (this or `scenario`, the last set "
        f"counts): {_NUMBERED}; 0: as `scenario` says (a TOML file)", "integer", minimum=0,
        maximum=len(SCENARIO_NUMBERS)),
    Var("predict_lagged_inputs", "parameter", "",
        "Predict the string's waves at its predicted state (the `_predicted` inputs) from the last two "
        "communication points, v(t) + h (v(t) − v(t − h_prev)) / h_prev, instead of taking them as set: for a "
        "master that only wires outputs to inputs (they then lag a step); no effect on the string", "bool"),
    Var("follow_scenario_schedules", "parameter", "",
        "Take surface controls and rock energy from the scenario's time tables (else from the inputs)", "bool"),
    Var("string.sections[0].length", "parameter", "m", "Drill-pipe length", minimum=0.0),
    Var("string.sections[0].outer_diameter", "parameter", "m", "Drill-pipe outer diameter", minimum=0.0),
    Var("string.sections[0].inner_diameter", "parameter", "m", "Drill-pipe inner diameter", minimum=0.0),
    Var("string.sections[1].length", "parameter", "m", "BHA length (with the PDM)", minimum=0.0),
    Var("string.sections[1].outer_diameter", "parameter", "m", "BHA outer diameter", minimum=0.0),
    Var("string.sections[1].inner_diameter", "parameter", "m", "BHA inner diameter", minimum=0.0),
    Var("hole.sections[0].depth", "parameter", "m", "Casing shoe measured depth", minimum=0.0),
    Var("hole.sections[0].diameter", "parameter", "m", "Casing inner diameter", minimum=0.0),
    Var("hole.sections[0].friction_factor", "parameter", "1", "Coulomb friction factor in casing", minimum=0.0),
    Var("hole.sections[1].depth", "parameter", "m", "Open-hole measured depth", minimum=0.0),
    Var("hole.sections[1].diameter", "parameter", "m", "Open-hole diameter", minimum=0.0),
    Var("hole.sections[1].friction_factor", "parameter", "1", "Coulomb friction factor in open hole", minimum=0.0),
    Var("mud.density", "parameter", "kg/m3", "Mud density at rest ρ0", minimum=0.0),
    Var("mud.sound_speed", "parameter", "m/s", "Sound speed of the mud at rest c", minimum=0.0),
    Var("mud.yield_stress", "parameter", "Pa", "Herschel–Bulkley yield stress τy", minimum=0.0),
    Var("mud.consistency", "parameter", "Pa.s^n", "Herschel–Bulkley consistency K", minimum=0.0),
    Var("mud.flow_index", "parameter", "1", "Herschel–Bulkley flow index n", minimum=0.0),
    Var("steel.density", "parameter", "kg/m3", "Steel density", minimum=0.0),
    Var("steel.youngs_modulus", "parameter", "Pa", "Young's modulus E", minimum=0.0),
    Var("steel.poisson_ratio", "parameter", "1", "Poisson's ratio ν", minimum=0.0, maximum=0.5),
    Var("pdm.rated_flow", "parameter", "m3/s", "Rated motor flow Q_nom", minimum=0.0),
    Var("pdm.idle_speed", "parameter", "rad/s", "Idle speed at rated flow Ω_I", minimum=0.0),
    Var("pdm.stall_torque", "parameter", "N.m", "Braking (stall) torque at rated flow B_max", minimum=0.0),
    Var("pdm.nonlinearity", "parameter", "1", "Nonlinearity of the mechanical characteristic β", minimum=0.0),
    Var("pdm.rotor_inertia", "parameter", "kg.m2", "Effective rotor + bit inertia J_r", minimum=0.0),
    Var("pdm.drag_coefficient", "parameter", "1/(m.s)", "Idle drag coefficient ξ_d", minimum=0.0),
    Var("bit.diameter", "parameter", "m", "Bit diameter", minimum=0.0),
    Var("bit.nozzle_area", "parameter", "m2", "Total nozzle area", minimum=0.0),
    Var("bit.wob_initial", "parameter", "N", "Weight on bit of the initial steady state", minimum=0.0),
    Var("bit.wear_flat_width", "parameter", "m", "Total wear-flat width l (0: sharp)", minimum=0.0),
    Var("bit.cutting_ratio", "parameter", "1", "Cutting-force ratio ζ", minimum=0.0),
    Var("bit.contact_slope", "parameter", "1", "Contact slope κ", minimum=0.0),
    Var("bit.wear_friction", "parameter", "1", "Wear-flat friction μ", minimum=0.0),
    Var("drawworks.drum_inertia", "parameter", "kg.m2", "Drum inertia J_w", minimum=0.0),
    Var("drawworks.drum_radius", "parameter", "m", "Mean spooling radius r_w", minimum=0.0),
    Var("drawworks.brake_time_constant", "parameter", "s", "Brake time constant T_w", minimum=0.0),
    Var("numerics.cell_length", "parameter", "m", "Finite-volume cell length Δs", minimum=0.0),
    Var("numerics.courant", "parameter", "1", "Courant number K", minimum=0.0, maximum=1.0),
)

# The autodriller's keys (MODEL.md §12), on the units that run it: the Autodriller and the
# monolithic DrillingSystem. Its set point follows the scenario's schedule (or an input).
AUTODRILLER_PARAMETERS = (
    Var("autodriller.mode", "parameter", "",
        "What the autodriller holds: off, wob, differential_pressure or rop", "string"),
    Var("autodriller.wob_kp", "parameter", "N.m/N", "Proportional gain of the wob mode", minimum=0.0),
    Var("autodriller.wob_ki", "parameter", "N.m/(N.s)", "Integral gain of the wob mode", minimum=0.0),
    Var("autodriller.differential_pressure_kp", "parameter", "N.m/Pa",
        "Proportional gain of the differential_pressure mode", minimum=0.0),
    Var("autodriller.differential_pressure_ki", "parameter", "N.m/(Pa.s)",
        "Integral gain of the differential_pressure mode", minimum=0.0),
    Var("autodriller.rop_kp", "parameter", "N.s", "Proportional gain of the rop mode (N·m per m/s)", minimum=0.0),
    Var("autodriller.rop_ki", "parameter", "N", "Integral gain of the rop mode (N·m per m)", minimum=0.0),
    Var("autodriller.sample_period", "parameter", "s", "Sample period Δt_c of the digital PI", minimum=0.0),
    Var("autodriller.output_limit", "parameter", "N.m", "Limit ΔB_max of the control torque offset", minimum=0.0),
    Var("autodriller.rate_limit", "parameter", "N.m/s", "Rate limit r_max of the control torque offset",
        minimum=0.0),
)

# The top drive's keys (MODEL.md §12), on the units that run it: the TopDrive and the monolithic
# DrillingSystem. Its set speed ω_g follows surface.rotary_speed (or an input).
TOP_DRIVE_PARAMETERS = (
    Var("top_drive.mode", "parameter", "",
        "What sets the top speed: prescribed (ω(0) = ω_g), pi (the PI speed loop on ω_g) or impedance "
        "(the loop on ω_ref = ω_g − (T_s − T̄_s)/Z_t)", "string"),
    Var("top_drive.inertia", "parameter", "kg.m2", "Inertia J_td of motor, gearbox and quill", minimum=0.0),
    Var("top_drive.kp", "parameter", "N.m.s", "Proportional gain k_p of the speed loop (N·m per rad/s)",
        minimum=0.0),
    Var("top_drive.ki", "parameter", "N.m", "Integral gain k_i of the speed loop (N·m per rad)", minimum=0.0),
    Var("top_drive.torque_limit", "parameter", "N.m", "Motor torque limit T_max", minimum=0.0),
    Var("top_drive.torque_lag", "parameter", "s", "Time constant τ_m of the motor torque (0: none)", minimum=0.0),
    Var("top_drive.filter_corner_frequency", "parameter", "Hz",
        "Corner frequency f_c of the impedance mode's surface-torque low-pass", minimum=0.0),
    Var("top_drive.impedance_scale", "parameter", "1",
        "The impedance mode's Z_t as a multiple of the top pipe cell's I_p sqrt(ρ G)", minimum=0.0),
)

# Calculated by every unit from its parameters: what a master needs to pick a communication step.
CALCULATED_PARAMETERS = (
    Var("solver_step", "calculatedParameter", "s",
        "Time step Δt of the shared solver for these parameters (a communication step is taken as whole "
        "steps of it and one shorter step of the rest)", minimum=0.0),
)

_SCENARIO_DEFAULT = "paper"


class Unit:
    """Common part: parameters → scenario → shared steady state; named values; state."""

    VARIABLES: tuple = ()
    DESCRIPTION = ""
    STAMPS: tuple = ()   # outputs the unit writes itself, beside its compiled step's
    OWN_PARAMETERS: dict = {}   # parameters of this unit alone (not scenario keys), with their defaults
    # the results columns its variables carry: {variable: ((column, scale to drilling units), ...)}
    # (drillsim.cosim.subsystems.result_sources picks each column's source in a system)
    RESULTS: dict = {}

    def __init__(self):
        self.parameters = {"scenario": _SCENARIO_DEFAULT, "follow_scenario_schedules": True,
                           "predict_lagged_inputs": False, **self.OWN_PARAMETERS}
        self.overrides = {}
        self.parameters_set = False  # whether a host set any parameter (else the default scenario runs)
        # the inputs a master has set (FMI fmi2SetReal, or set()): a partner's law for the step
        # that follows is taken only where it is wired, an unset input keeping its start value
        self.inputs_set = set()
        self.values = {}
        self.initialised = False
        self.terminated = False
        self._configure()
        self._ensure_started()

    # -- variables
    @classmethod
    def variables(cls):
        return SCENARIO_PARAMETERS + CALCULATED_PARAMETERS + cls.VARIABLES

    @classmethod
    def variable(cls, name):
        table = cls.__dict__.get("_BY_NAME")  # this class's own, not a base's
        if table is None:
            table = {v.name: v for v in cls.variables()}
            cls._BY_NAME = table
        try:
            return table[name]
        except KeyError:
            raise UnitError(f"unknown variable {name!r}") from None

    def get(self, name):
        v = self.variable(name)
        if v.causality == "parameter":
            if name == "scenario_number":
                scenario = self.parameters["scenario"]
                return SCENARIO_NUMBERS.index(scenario) + 1 if scenario in SCENARIO_NUMBERS else 0
            if name in self.parameters:
                return self.parameters[name]
            return self._scenario_value(name)
        self._ensure_started()
        if v.causality == "calculatedParameter":
            return self.dt
        return self.values[name]

    def set(self, name, value):
        v = self.variable(name)
        if self.terminated:
            raise UnitError(f"{name} = {value!r}: the unit is terminated")
        if v.causality in ("output", "calculatedParameter"):
            raise UnitError(f"{name} is an output and cannot be set" if v.causality == "output"
                            else f"{name} is calculated from the parameters and cannot be set")
        if v.kind == "real":
            value = float(value)
            why = v.refusal(value)
            if why:
                raise UnitError(why)
        elif v.kind == "integer":
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not (
                    v.minimum <= value <= v.maximum):
                raise UnitError(f"{name} = {value!r}: not a whole number in {v.minimum} … {v.maximum} "
                                f"({_NUMBERED})")
            value = int(value)
        if v.causality == "parameter":
            if self.initialised:
                raise UnitError(f"{name} = {value!r}: parameters are fixed after initialisation")
            old = (dict(self.parameters), dict(self.overrides))
            if name == "scenario_number":
                if value:  # 0 leaves the choice to `scenario` (what it reads while that names a file)
                    self.parameters["scenario"] = SCENARIO_NUMBERS[value - 1]
            elif name in self.parameters:
                self.parameters[name] = value
            else:
                self.overrides[name] = value
            try:
                self._configure()
            except UnitError:
                self.parameters, self.overrides = old
                self._configure()
                raise
            self.parameters_set = True
        else:
            self._ensure_started()
            self.values[name] = value
            self.inputs_set.add(name)

    def wired(self, names):
        """Whether a master has set every one of these inputs (a law it offers is wired)."""
        return self.inputs_set.issuperset(names)

    def _scenario_value(self, dotted):
        node = self.scenario
        for part in dotted.replace("[", ".").replace("]", "").split("."):
            node = node[int(part)] if isinstance(node, list) else node[part]
        return node

    def _configure(self):
        """Scenario + overrides, validated now (cheap); the steady state and the start values
        follow on first use, so that setting many parameters costs one steady state."""
        overrides = [f"{k.replace('[', '.').replace(']', '')}={v!r}" for k, v in self.overrides.items()]
        try:
            self.scenario = load_scenario(self.parameters["scenario"], overrides=overrides)
        except ScenarioError as err:
            raise UnitError("scenario: " + "; ".join(err.problems or [str(err)])) from None
        except (KeyError, IndexError) as err:
            raise UnitError(f"parameter refers to a missing scenario entry: {err}") from None
        self._started = False

    def _ensure_started(self):
        if not self._started:
            try:
                self.steady = _steady_cached(self.scenario)
            except (SteadyStateError, CourantError) as err:
                raise UnitError(f"scenario {self.parameters['scenario']!r} with these parameters: {err}") from None
            self.dt = self.steady.model.dt
            self._checked_step = (None, (0, 0.0))  # (h, its split) of check_step, for this dt
            self.values = {}
            self._start()
            for v in self.VARIABLES:  # a steady state: both stages of a step see the same values
                for sfx in (heun.PREDICTED, heun.PREDICTOR):
                    if v.name.endswith(sfx) and v.name not in self.values:
                        self.values[v.name] = self.values[v.name[:-len(sfx)]]
            self._started = True

    def _start(self):
        raise NotImplementedError

    # -- lifecycle
    def initialise(self):
        self._ensure_started()
        self.initialised = True

    def check_step(self, t, h):
        """(whole solver steps, rest) making up the communication step h: h itself when it is a
        whole multiple of the solver step (to 1e-6 of a step: a host's time base, libcosim's
        integer nanoseconds, rounds it), else the whole steps it holds and one shorter step of
        the rest (0 < rest < dt), so that any positive step is taken within the Courant limit."""
        if self.terminated:
            raise UnitError("do_step after terminate")
        if not self.initialised:
            raise UnitError("do_step before initialisation")
        checked = self._checked_step
        if h == checked[0]:  # the communication step of the last step, and the same solver step
            return checked[1]
        refusal = step_refusal(h, self.dt)
        if refusal is not None:
            raise UnitError(refusal)
        split = step_split(h, self.dt)
        self._checked_step = (h, split)
        return split

    def predict_lagged_inputs(self, t, h):
        """With the parameter predict_lagged_inputs: the `_predicted` twins of the string's waves
        this unit takes, extrapolated from their values at this and the last communication point
        to t + h, as the coordinator's linear extrapolation does (the same arithmetic, so the same
        numbers); at the first step, as set. The history is kept among the values, so that a
        rolled-back step and the FMU state carry it."""
        if not self.parameters["predict_lagged_inputs"]:
            return
        names = type(self).__dict__.get("_LAGGED")
        if names is None:
            inputs = {v.name for v in self.VARIABLES if v.causality == "input"}
            names = tuple(n for n in PREDICTED if n in inputs and n + "_predicted" in inputs)
            type(self)._LAGGED = names
        v = self.values
        h_before = v.get("history.step", 0.0)
        if h_before > 0.0:
            scale = h / h_before
            for name in names:
                v[name + "_predicted"] = (v[name] - v["history." + name]) * scale + v[name]
        for name in names:
            v["history." + name] = v[name]
        v["history.step"] = h

    def solver_steps(self, t, h):
        """check_step for the units that march the solver: (whole solver steps, rest) in h."""
        n, rest = self.check_step(t, h)
        if n > MAX_SOLVER_STEPS:
            raise UnitError(step_refusal(h, self.dt, MAX_SOLVER_STEPS))
        return n, rest

    def step(self, t, h):
        raise NotImplementedError

    def terminate(self):
        self.terminated = True

    # -- state (for get/set FMU state and serialisation): JSON-able
    def get_state(self):
        return {"values": dict(self.values)}

    def set_state(self, state):
        self.values = dict(state["values"])

    # -- rollback of one step (in this process only): copies, nothing encoded
    def snapshot(self):
        """Everything a step changes, copied, for restore() after a refused step."""
        return dict(self.values)

    def restore(self, snap):
        self.values = dict(snap)

    @classmethod
    def real_outputs(cls):
        names = cls.__dict__.get("_real_outputs")
        if names is None:
            names = tuple(v.name for v in cls.VARIABLES if v.causality == "output" and v.kind == "real")
            cls._real_outputs = names
        return names

    def nonfinite_outputs(self):
        """Names of the Real outputs that are not finite (none after a sound step)."""
        names, v = self.real_outputs(), self.values
        total = sum(map(v.__getitem__, names))
        if total - total == 0.0:  # finite: so is every term (nan and ±inf stay in a sum)
            return []
        return [name for name in names if not math.isfinite(v[name])]


_STEADY_CACHE = {}


def _steady_cached(sc):
    """The steady state of a scenario, computed once per process per scenario content."""
    import json
    key = json.dumps(sc, sort_keys=True)
    st = _STEADY_CACHE.get(key)
    if st is None:
        st = steady_state(sc)
        _STEADY_CACHE.clear()  # keep one: a sweep of parameters should not grow memory
        _STEADY_CACHE[key] = st
    return st


def _flat(inputs, outputs):
    """What a compiled step needs of a unit: a reader of its named values in the order of
    `inputs` (one C call), the array they go in, and the array of `outputs`."""
    return operator.itemgetter(*inputs), np.empty(len(inputs)), np.empty(len(outputs))


def _schedule_at(model, row, x):
    return float(schedule_value(model.sched_keys, model.sched_values, model.sched_len, row, x))


class _SolverUnit(Unit):
    """A unit that owns a running solver (self.sim, a drillsim.monolithic.Simulation): its state
    and rollback carry the solver's arrays beside the named values."""

    def get_state(self):
        return {"values": dict(self.values), "solver": self.sim.get_state()}

    def set_state(self, state):
        self.values = dict(state["values"])
        self.sim.set_state(state["solver"])

    def snapshot(self):
        return dict(self.values), self.sim.snapshot()

    def restore(self, snap):
        self.values = dict(snap[0])
        self.sim.restore(snap[1])


# ----------------------------------------------------------------------------- string

# the string's surface readings (stages.STRING_READINGS), with what each is
_READING_VARS = {v.name: v for v in (
    Var("hook_load", "output", "N", "Effective tension at the top T_e(0)"),
    Var("standpipe_pressure", "output", "Pa", "Pipe pressure at the surface P_i(0)"),
    Var("surface_torque", "output", "N.m", "Torque at the rotary table −B(0)"),
    Var("bottomhole_pressure", "output", "Pa", "Annulus pressure at the bit P_o(L)"),
)}
# the top's wave families as the string publishes them (stages.STRING_TOP): axial, torsional
STRING_TOP_FAMILIES = tuple(tuple(name for name, _slot in STRING_TOP[i:i + 2]) for i in range(0, len(STRING_TOP), 2))

class StringHydraulicsUnit(_SolverUnit):
    """Mud in pipe and annulus, axial and torsional string: the PDE part."""
    DESCRIPTION = ("Drill string and mud (pipe + annulus): compressible flow, axial and torsional "
                   "waves; Godunov-type finite volumes (Tikhonov et al. 2019).")
    # The top speed's source is a parameter, not the scenario's top_drive.mode: without it the
    # string is the rotary table's whatever the scenario says (as before there was a TopDrive FMU),
    # and a system with a TopDrive binds it (drillsim.cosim.subsystems.SYSTEM_BINDINGS).
    OWN_PARAMETERS = {"top_drive_partner": False}
    # without a top-drive partner the top speed is the prescribed rotary_speed and the drive's
    # torque the surface torque
    RESULTS = {"standpipe_pressure": (("standpipe_pressure_MPa", 1e-6),),
               "bottomhole_pressure": (("bottomhole_pressure_MPa", 1e-6),),
               "surface_torque": (("surface_torque_kNm", 1e-3), ("top_drive_motor_torque_kNm", 1e-3)),
               "rotary_speed": (("top_drive_rpm", RPM),)}
    VARIABLES = (
        Var("top_drive_partner", "parameter", "",
            "Take the top speed ω(0) from a top-drive partner's velocity law (the top_drive_speed inputs: a "
            "TopDrive FMU), re-evaluated against the top torsional wave in every stage; false: the rotary "
            "table's rotary_speed", "bool"),
        Var("pump_rate", "input", "m3/s", "Pump rate at the standpipe Q_g", minimum=0.0),
        Var("back_pressure", "input", "Pa", "Wellhead back-pressure P_g", minimum=0.0),
        Var("rotary_speed", "input", "rad/s", "Rotary table speed ω_g (without top_drive_partner)"),
        *_ports(("surface_velocity", "motor_mass_flow", "bit_velocity", "stator_speed",
                 "surface_velocity_slope", "surface_velocity_invariant", "motor_mass_flow_slope",
                 "motor_mass_flow_invariant", "bit_velocity_slope", "bit_velocity_invariant",
                 "stator_speed_slope", "stator_speed_invariant"), "input", heun.PREDICTOR),
        *_ports(("top_drive_speed", "top_drive_speed_slope", "top_drive_speed_invariant"), "input", heun.PREDICTOR),
        *_ports(DRAWWORKS_NEXT + PDM_NEXT_FOR_STRING + ("bit_velocity_next", "bit_velocity_slope_next"), "input",
                heun.PREDICTOR),
        _port("bit_torque_time", "input"),
        # what the string publishes, from the stages' tables of it (each wave family's invariant
        # and impedance with its predicted twins, the surface readings, the bottom's waves)
        *(v for family in STRING_TOP_FAMILIES for v in _ports(family, "output", heun.PREDICTED)),
        *(_READING_VARS[name] for name, _slot in STRING_READINGS),
        *_ports(tuple(name for name, _slot in STRING_BOTTOM), "output", heun.PREDICTED),
        Var(STRING_ANNULUS_DENSITY[0], "output", "kg/m3", "Mud density in the annulus's last cell", minimum=0.0),
    )
    # the partners' velocity laws, by stage (predictor, corrector), into the solver's bvel slots
    _BVEL = tuple((law + slot + j, name + part + sfx)
                  for law, sfx in ((0, heun.PREDICTOR), (L.N_BVEL_LAW, ""))
                  for slot, name in ((L.BV_TOP_U, "surface_velocity"), (L.BV_BOTTOM_W, "motor_mass_flow"),
                                     (L.BV_BOTTOM_U, "bit_velocity"), (L.BV_BOTTOM_OMEGA, "stator_speed"),
                                     (L.BV_TOP_OMEGA, "top_drive_speed"))
                  for j, part in enumerate(("", "_slope", "_invariant")))
    _BVEL_AT = np.array([slot for slot, _name in _BVEL], dtype=np.intp)
    _read_bvel = staticmethod(operator.itemgetter(*(name for _slot, name in _BVEL)))

    def _start(self):
        self.sim = Simulation(self.scenario, steady=self.steady)
        self.sim.ports = string_alone_ports(TopTorsionLaw.VELOCITY_LAW if self.parameters["top_drive_partner"]
                                            else TopTorsionLaw.ROTARY_TABLE)
        p = self.steady.point
        inp = self.steady.inputs
        self.values.update({
            "pump_rate": float(inp[L.IN_QG]), "back_pressure": float(inp[L.IN_PG]),
            "rotary_speed": float(inp[L.IN_OMG]), "surface_velocity": p["rop_m_per_s"],
            "motor_mass_flow": p["mass_flow_kg_s"], "bit_velocity": p["rop_m_per_s"],
            "stator_speed": p["stator_speed_rad_s"], "top_drive_speed": float(inp[L.IN_OMG]),
            "surface_velocity_slope": 0.0, "motor_mass_flow_slope": 0.0, "bit_velocity_slope": 0.0,
            "stator_speed_slope": 0.0, "top_drive_speed_slope": 0.0,
            "hook_load": p["hook_load_N"], "standpipe_pressure": p["standpipe_pressure_Pa"],
            "surface_torque": p["surface_torque_Nm"], "bottomhole_pressure": p["bottomhole_pressure_Pa"],
        })
        self._published = np.empty(len(STRING_PUBLISHED))
        self._publish(stepped=False)
        self.values["surface_velocity_invariant"] = self.values["top_axial_invariant"]
        self.values["motor_mass_flow_invariant"] = self.values["pipe_invariant"] - self.values["annulus_invariant"]
        self.values["bit_velocity_invariant"] = self.values["axial_invariant"]
        self.values["stator_speed_invariant"] = self.values["torsional_invariant"]
        self.values["top_drive_speed_invariant"] = self.values["top_torsional_invariant"]
        for n in DRAWWORKS_LAW + PDM_STRING_LAWS + ("bit_velocity", "bit_velocity_slope"):   # the steady laws hold
            self.values[n + "_next"] = self.values[n]
        self.values["bit_torque_time"] = -self.dt

    def _publish(self, stepped=True):
        """The string's published values (stages.publish_string_ends); at the start only its end
        contexts (the readings are the steady state's, its predicted state is the same)."""
        s, m, ws = self.sim, self.sim.model, self.sim.ws
        out = self._published
        publish_string_ends(s.U, s.rho, m.cells, m.faces, m.params, ws.diag, ws.ctx_top, ws.ctx_bottom, out)
        if stepped:
            self.values.update(zip(STRING_PUBLISHED, out.tolist()))
        else:
            self.values.update(zip(STRING_PUBLISHED[:STRING_ENDS], out[:STRING_ENDS].tolist()))

    # each partner's velocity law and the string's own wave it is solved against in the
    # predictor stage: equal when the law was made in this step (a Gauss-Seidel pass), not when
    # the master lags it (Jacobi: made in the step before, against the waves before)
    _LAW_WAVES = (("surface_velocity", lambda v: v["top_axial_invariant"]),
                  ("motor_mass_flow", lambda v: v["pipe_invariant"] - v["annulus_invariant"]),
                  ("stator_speed", lambda v: v["torsional_invariant"]),
                  ("top_drive_speed", lambda v: v["top_torsional_invariant"]),
                  ("bit_velocity", lambda v: v["axial_invariant"]))

    # the laws a partner also offers for the step that follows (NEXT_STEP_LAWS): the drum's and
    # the motor's made by taking that step (taken as they are), the bit's at that step's rock
    # (its value and slope; their change from the last such law extrapolated)
    _TAKEN_NEXT = ("surface_velocity", "motor_mass_flow", "stator_speed")
    _AT_NEXT_ROCK = ("bit_velocity", "bit_velocity_slope")

    @staticmethod
    def _offered(law):
        """The inputs that carry a partner's law (or value) `law` for the step that follows."""
        parts = ("", "_slope", "_invariant") if law in StringHydraulicsUnit._TAKEN_NEXT else ("",)
        return tuple(law + part + "_next" + stage for part in parts for stage in ("", heun.PREDICTOR))

    def predict_lagged_inputs(self, t, h):
        """With the parameter predict_lagged_inputs: a partner's velocity law made in the step
        before (its invariant is not the string's current wave; the bit's: stamped bit_torque_time
        < t) is extrapolated to this step from the last two it received, L + h (L − L_prev) /
        h_prev, value, slope and invariant of both stages alike — but the drum's and the motor's
        laws are taken as they made them for this step (`_next`), and the bit's value and slope
        start from its law at this step's rock, L_next + h (L − L_next,prev) / h_prev, so that
        neither a partner's state (the motor's fast rotor) nor a rock change is extrapolated
        across. The top drive's law is extrapolated."""
        if not self.parameters["predict_lagged_inputs"]:
            return
        v = self.values
        h_before = v.get("history.step", 0.0)
        twins = ("", heun.PREDICTOR)
        for law, wave in self._LAW_WAVES:
            names = [law + part + stage for part in ("", "_slope", "_invariant") for stage in twins]
            received = [v[n] for n in names]
            if law == "bit_velocity":
                lagged = h_before > 0.0 and v["bit_torque_time"] + 0.5 * h <= t
            else:
                lagged = h_before > 0.0 and v[law + "_invariant_predictor"] != wave(v)
            if lagged and law in self._TAKEN_NEXT and self.wired(self._offered(law)):
                for part in ("", "_slope", "_invariant"):
                    for stage in twins:
                        v[law + part + stage] = v[law + part + "_next" + stage]
            elif lagged:
                scale = h / h_before
                for n in names:
                    base = n.replace(heun.PREDICTOR, "")
                    if base in self._AT_NEXT_ROCK and self.wired(self._offered(base)):
                        nxt = base + "_next" + n[len(base):]
                        v[n] = (v[n] - v["history." + nxt]) * scale + v[nxt]
                    else:
                        v[n] = (v[n] - v["history." + n]) * scale + v[n]
            for n, x in zip(names, received):
                v["history." + n] = x
        for base in self._AT_NEXT_ROCK:
            for stage in twins:
                v["history." + base + "_next" + stage] = v[base + "_next" + stage]
        v["history.step"] = h

    def step(self, t, h):
        n, rest = self.solver_steps(t, h)
        self.predict_lagged_inputs(t, h)
        s = self.sim
        s.follow_schedules = bool(self.parameters["follow_scenario_schedules"])
        v = self.values
        if not s.follow_schedules:
            s.ws.inputs[L.IN_QG] = v["pump_rate"]
            s.ws.inputs[L.IN_PG] = v["back_pressure"]
            s.ws.inputs[L.IN_OMG] = v["rotary_speed"]
        s.ws.bvel[self._BVEL_AT] = self._read_bvel(v)
        if n:
            s.advance(n, last_only=True)   # no rows: memory does not grow with the step (P2)
        if rest:
            s.advance_short(rest)
        self._publish()


# ----------------------------------------------------------------------------- drawworks

class DrawworksUnit(Unit):
    """Drum and brake (eqs. 28, 30) against the string's axial characteristic at the top.

    A step is the solver's Heun step of the drum: a predictor stage against the string's waves
    at the step's start, a corrector stage from its result against the waves at the string's
    predicted state, and the mean of start and corrector as the new state."""
    DESCRIPTION = "Drawworks: drum inertia and brake time constant, solved against the string's top wave."
    # the autodriller's ΔB_wg is what the drawworks receives (no output carries it)
    RESULTS = {"surface_velocity": (("srp_m_per_h", 3600.0),), "hook_load": (("hook_load_kN", 1e-3),),
               "control_torque_offset": (("autodriller_offset_kNm", 1e-3),)}
    VARIABLES = (
        *_ports(("top_axial_invariant", "top_axial_impedance"), "input", heun.PREDICTED),
        Var("control_torque_offset", "input", "N.m",
            "Control torque B_wg as a change from the steady brake torque: with follow_scenario_schedules "
            "added to the scenario's surface.control_torque_offset (an autodriller's ΔB_wg), else the whole change"),
        *_ports(("surface_velocity", "surface_velocity_slope", "surface_velocity_invariant"), "output",
                heun.PREDICTOR),
        *_ports(DRAWWORKS_NEXT, "output", heun.PREDICTOR),
        Var("hook_load", "output", "N", "Hook load T_e(0) = C − Z u(0)"),
        Var("brake_torque", "output", "N.m", "Brake torque B_w"),
        Var("block_position", "output", "m", "Travelling-block displacement since the start (down +)"),
    )

    def _start(self):
        p = self.steady.point
        self.brake_base = p["brake_torque_Nm"]
        z = float(self.steady.model.cells[L.C_ZA, 0])
        self.values.update({
            "top_axial_invariant": p["hook_load_N"] + z * p["rop_m_per_s"], "top_axial_impedance": z,
            "control_torque_offset": (0.0 if self.parameters["follow_scenario_schedules"]
                                      else _schedule_at(self.steady.model, S_BWG, 0.0)),
            "surface_velocity": p["rop_m_per_s"], "hook_load": p["hook_load_N"],
            "brake_torque": p["brake_torque_Nm"], "block_position": 0.0,
            "surface_velocity_slope": 0.0, "surface_velocity_invariant": p["hook_load_N"] + z * p["rop_m_per_s"],
            "state.drum_velocity": p["rop_m_per_s"],
        })
        for n in DRAWWORKS_LAW:   # the steady law: the same in every step
            self.values[n + "_next"] = self.values[n]
        self._read, self._x, self._out = _flat(DRAWWORKS_INPUTS, DRAWWORKS_OUTPUTS)

    def step(self, t, h):
        self.check_step(t, h)
        self.predict_lagged_inputs(t, h)
        offset = offset_next = self.values["control_torque_offset"]
        if self.parameters["follow_scenario_schedules"]:
            offset = _schedule_at(self.steady.model, S_BWG, t) + offset
            offset_next = _schedule_at(self.steady.model, S_BWG, t + h) + offset_next
        x = self._x
        x[:] = self._read(self.values)
        # the law of the step that follows, for a string that steps beside the drawworks
        drawworks_step(x, self.steady.model.params, self.brake_base + offset, self.brake_base + offset_next, h,
                       bool(self.parameters["predict_lagged_inputs"]), self._out)
        self.values.update(zip(DRAWWORKS_OUTPUTS, self._out.tolist()))


# ----------------------------------------------------------------------------- top drive

class TopDriveUnit(Unit):
    """Top drive (MODEL.md §12, physics.top_drive) against the string's torsional characteristic
    at the top, B(0) = C_t − Z_t ω(0): the drum's counterpart at the top torsion port.

    A step is the solver's Heun step of the drive (ports.top_drive_law, the monolithic DRIVE
    law): a predictor stage against the string's top torsional wave at the step's start, a
    corrector stage from its result against the wave at the string's predicted state, and the
    mean of start and corrector as the new state (ω_td, T_i, T_m, T̄_s). The string takes the
    speed as a velocity law ω + (dω/dC_t)(C_t − C_t,ref) (its top_drive_partner parameter).
    With top_drive.mode = prescribed the drive is the rotary table: ω(0) = ω_g, slope 0."""
    DESCRIPTION = ("Top drive: inertia J_td and PI speed loop (plain or impedance-matched), solved against "
                   "the string's top torsional wave.")
    # the corrector stage's, as the monolithic diagnostics
    RESULTS = {"top_drive_speed": (("top_drive_rpm", RPM),),
               "top_drive_motor_torque": (("top_drive_motor_torque_kNm", 1e-3),)}
    VARIABLES = (
        *TOP_DRIVE_PARAMETERS,
        *_ports(("top_torsional_invariant", "top_torsional_impedance"), "input", heun.PREDICTED),
        Var("rotary_speed", "input", "rad/s",
            "Set speed ω_g (without follow_scenario_schedules; else the scenario's surface.rotary_speed)"),
        *_ports(("top_drive_speed", "top_drive_speed_slope", "top_drive_speed_invariant"), "output",
                heun.PREDICTOR),
        Var("top_drive_motor_torque", "output", "N.m",
            "Motor torque T_m (prescribed: the surface torque T_s = Z_t ω(0) − C_t)"),
    )

    def _start(self):
        st = self.steady
        p = st.point
        b = st.bstate
        omega = float(st.inputs[L.IN_OMG])
        z = float(st.model.cells[L.C_ZT, 0])
        c = float(z * p["rotary_speed_rad_s"] - p["surface_torque_Nm"])   # T_s = Z_t ω(0) − C_t
        self.drive = self.scenario["top_drive"]["mode"] != "prescribed"
        self.values.update({
            "top_torsional_invariant": c, "top_torsional_impedance": z, "rotary_speed": omega,
            "top_drive_speed": float(p["rotary_speed_rad_s"]), "top_drive_speed_slope": 0.0,
            "top_drive_speed_invariant": c, "top_drive_motor_torque": float(b[L.B_TD_TORQUE]),
            "state.top_drive_speed": float(b[L.B_TD_SPEED]), "state.integral_torque": float(b[L.B_TD_INTEGRAL]),
            "state.motor_torque": float(b[L.B_TD_TORQUE]), "state.filtered_torque": float(b[L.B_TD_FILTERED]),
        })
        self._read, self._x, self._out = _flat(TOP_DRIVE_INPUTS, TOP_DRIVE_OUTPUTS)

    def step(self, t, h):
        self.check_step(t, h)
        self.predict_lagged_inputs(t, h)
        omega_set = self.values["rotary_speed"]
        if self.parameters["follow_scenario_schedules"]:
            omega_set = _schedule_at(self.steady.model, L.S_OMG, t)
        x = self._x
        x[:] = self._read(self.values)
        top_drive_step(x, self.steady.model.params, omega_set, self.drive, h, self._out)
        self.values.update(zip(TOP_DRIVE_OUTPUTS, self._out.tolist()))


# ----------------------------------------------------------------------------- motor

class PdmUnit(Unit):
    """Positive displacement motor: rotor ODE, characteristic, pressure drop — solved against the
    string's torsional and fluid characteristics at the bit, with the bit's torque and nozzle
    loss linearised by the bit unit.

    A step is the solver's Heun step of the rotor: a predictor stage against the string's waves at
    the step's start and the bit's predictor-stage laws, a corrector stage from its result against
    the waves at the string's predicted state and the bit's corrector-stage laws; the rotor speed
    moves to the mean of start and corrector, the outputs are the corrector stage's."""
    DESCRIPTION = "PDM: rotor (J_r), mechanical and hydro-mechanical characteristics, with the bit's laws linearised."
    RESULTS = {"bit_speed": (("bit_rpm", RPM),), "stator_speed": (("stator_rpm", RPM),),
               "motor_flow_rel": (("motor_flow_rel", 1.0),), "pdm_pressure_drop": (("pdm_dp_MPa", 1e-6),)}
    VARIABLES = (
        *_ports(("pipe_invariant", "annulus_invariant", "pipe_impedance", "annulus_impedance",
                 "torsional_invariant", "torsional_impedance", "bit_bore_area", "bit_annulus_area",
                 "bit_tvd", "bit_pipe_density", "axial_invariant"), "input", heun.PREDICTED),
        *_ports(("bit_on_bottom", "bit_torque", "bit_torque_slope", "bit_torque_speed",
                 "bit_torque_invariant", "bit_torque_invariant_slope", "bit_torque_next", "bit_torque_after_next",
                 "bit_torque_time", "nozzle_pressure_drop", "nozzle_slope", "nozzle_flow"), "input", heun.PREDICTOR),
        *_ports(("bit_speed", "transmitted_torque", "stator_speed", "motor_mass_flow", "motor_flow"),
                "output", heun.PREDICTOR),
        _port("motor_time", "output"),
        Var("motor_torque", "output", "N.m", "Motor torque B_m"),
        Var("motor_flow_rel", "output", "1", "Relative motor flow Q̄ = Q_i(L)/Q_nom"),
        Var("pdm_pressure_drop", "output", "Pa", "Motor pressure drop ΔP_d = ΔP_I + k_p B_m"),
        *_ports(("motor_density", "stalled", "motor_mass_flow_slope", "motor_mass_flow_invariant",
                 "stator_speed_slope", "stator_speed_invariant"), "output", heun.PREDICTOR),
        *_ports(PDM_NEXT, "output", heun.PREDICTOR),
    )
    _CTX = PDM_CONTEXT
    STAMPS = ("motor_time",)

    def _start(self):
        st = self.steady
        sim = Simulation(self.scenario, steady=st)
        ws = sim.ws
        m = st.model
        boundary_contexts(sim.U, sim.rho, m.cells, m.faces, m.params, ws.aux, ws.q, ws.slope,
                          ws.sigma, ws.q_left, ws.q_right, ws.ctx_top, ws.ctx_bottom)
        p = st.point
        for name, k in self._CTX:
            self.values[name] = float(ws.ctx_bottom[k])
        bit = BitUnit.linearisation(ws.ctx_bottom, p["bit_speed_rad_s"], True, False,
                                    p["intrinsic_energy_Pa"], p["tob_Nm"], p["motor_flow_rel"] * m.params[L.P_QNOM],
                                    ws.ctx_bottom[L.K_RHO_IN], m.params)
        self.values.update(bit)
        self.values["bit_torque_time"] = -self.dt  # the steady laws: made before the first step
        self.values["motor_time"] = -self.dt
        self.values.update({
            "bit_speed": p["bit_speed_rad_s"], "motor_torque": p["tob_Nm"], "transmitted_torque": p["tob_Nm"],
            "stator_speed": p["stator_speed_rad_s"], "motor_mass_flow": p["mass_flow_kg_s"],
            "motor_flow": p["motor_flow_rel"] * m.params[L.P_QNOM], "motor_flow_rel": p["motor_flow_rel"],
            "pdm_pressure_drop": p["motor_dp_Pa"], "stalled": 0.0,
            "motor_mass_flow_slope": 0.0, "stator_speed_slope": 0.0,
            "motor_mass_flow_invariant": float(ws.ctx_bottom[L.K_CI] - ws.ctx_bottom[L.K_CO]),
            "stator_speed_invariant": float(ws.ctx_bottom[L.K_CT]),
            "motor_density": p["mass_flow_kg_s"] / (p["motor_flow_rel"] * m.params[L.P_QNOM]),
            "state.rotor_speed": p["bit_speed_rad_s"],
        })
        nozzle = np.zeros(L.N_NOZZLE)   # the bit's nozzle law as a stage takes it
        nozzle[L.NZ_LINEAR] = 1.0
        nozzle[L.NZ_DP0], nozzle[L.NZ_SLOPE], nozzle[L.NZ_Q0] = (
            bit["nozzle_pressure_drop"], bit["nozzle_slope"], bit["nozzle_flow"])
        for n in PDM_STRING_LAWS:   # the steady state's laws: the same in every step
            self.values[n + "_next"] = self.values[n]
        self.values.update({
            "bit_speed_next": p["bit_speed_rad_s"], "transmitted_torque_next": p["tob_Nm"],
            "bit_speed_torque_slope": rotor_speed_torque_slope(p["bit_speed_rad_s"], p["tob_Nm"], self.dt,
                                                               ws.ctx_bottom, nozzle, m.params)})
        self._read, self._x, self._out = _flat(PDM_INPUTS, PDM_OUTPUTS)

    _AFTER_NEXT = ("bit_torque_after_next", "bit_torque_after_next" + heun.PREDICTOR)

    def step(self, t, h):
        self.check_step(t, h)
        self.predict_lagged_inputs(t, h)
        v = self.values
        if not self.wired(self._AFTER_NEXT):
            # a system that does not wire the bit's torque two rocks ahead: its look-ahead takes
            # the bit's torque at the next rock (a lag of one step only where the rock changes)
            for stage in ("", heun.PREDICTOR):
                v["bit_torque_after_next" + stage] = v["bit_torque_next" + stage]
        x = self._x
        x[:] = self._read(v)
        # the law of the step that follows, for a bit that steps beside the motor
        pdm_step(x, self.steady.model.params, t, h, bool(self.parameters["predict_lagged_inputs"]), self._out)
        self.values.update(zip(PDM_OUTPUTS, self._out.tolist()))
        self.values["motor_time"] = t


# ----------------------------------------------------------------------------- bit

class BitUnit(Unit):
    """Bit–rock interaction, hole depth and nozzle loss, solved against the string's axial
    characteristic at the bit for the motor's bit speed.

    A step is the solver's Heun step of the bit's position: a predictor stage against the
    string's axial wave at the step's start and the motor's predictor stage, a corrector stage
    from its result against the wave at the string's predicted state and the motor's corrector
    stage; the bit depth moves to the mean of start and corrector."""
    DESCRIPTION = "PDC bit: cutting and wear-flat law, hole depth, nozzle loss."
    RESULTS = {"rop": (("rop_m_per_h", 3600.0),), "wob": (("wob_kN", 1e-3),), "tob": (("tob_kNm", 1e-3),),
               "bit_depth": (("bit_depth_m", 1.0),)}
    VARIABLES = (
        *_ports(("axial_invariant", "axial_impedance"), "input", heun.PREDICTED),
        *_ports(("bit_speed", "transmitted_torque", "stalled", "motor_flow", "motor_density"), "input",
                heun.PREDICTOR),
        *_ports(PDM_NEXT_FOR_BIT, "input", heun.PREDICTOR),
        _port("motor_time", "input"),
        Var("intrinsic_energy", "input", "Pa", "Intrinsic specific energy of the rock e", minimum=0.0),
        Var("wob", "output", "N", "Weight on bit G_b"),
        Var("tob", "output", "N.m", "Torque on bit B_c"),
        *_ports(("bit_torque", "bit_torque_slope", "bit_torque_speed", "bit_torque_invariant",
                 "bit_torque_invariant_slope", "bit_torque_next", "bit_torque_after_next", "bit_torque_time",
                 "bit_on_bottom",
                 "bit_velocity", "bit_velocity_slope", "bit_velocity_invariant", "bit_velocity_next",
                 "bit_velocity_slope_next"), "output", heun.PREDICTOR),
        Var("rop", "output", "m/s", "Rate of penetration (0 off bottom)"),
        Var("depth_of_cut", "output", "m", "Depth of cut per revolution h"),
        Var("bit_depth", "output", "m", "Measured depth of the bit"),
        Var("hole_depth", "output", "m", "Measured depth of the hole bottom"),
        *_ports(("nozzle_pressure_drop", "nozzle_slope", "nozzle_flow"), "output", heun.PREDICTOR),
    )

    @staticmethod
    def linearisation(ctx, omega, on_bottom, stuck, e, transmitted_torque, q, rho, params):
        """The bit's outputs for the motor (stages.bit_linearisation) by name."""
        out = np.empty(len(BIT_LINEARISATION))
        bit_linearisation(ctx, omega, on_bottom, stuck, e, transmitted_torque, q, rho, params, out, 0)
        return dict(zip(BIT_LINEARISATION, out.tolist()))

    def _start(self):
        st = self.steady
        p = st.point
        m = st.model
        z = float(m.cells[L.C_ZA, -1])
        q = p["motor_flow_rel"] * m.params[L.P_QNOM]
        rho = p["mass_flow_kg_s"] / q if q != 0 else m.params[L.P_RHO0]
        self.values.update({
            "axial_invariant": -p["wob_N"] - z * p["rop_m_per_s"], "axial_impedance": z,
            "bit_speed": p["bit_speed_rad_s"], "transmitted_torque": p["tob_Nm"], "stalled": 0.0,
            "motor_flow": q, "motor_density": rho,
            # the motor's law is the motor's to give: none (slope 0) before a Pdm's reaches the bit
            "bit_speed_next": p["bit_speed_rad_s"], "transmitted_torque_next": p["tob_Nm"],
            "bit_speed_torque_slope": 0.0,
            "intrinsic_energy": p["intrinsic_energy_Pa"],
            "bit_depth": m.well.bit_depth, "hole_depth": m.well.bit_depth,
        })
        ctx = np.zeros(L.N_CONTEXT)
        ctx[L.K_CA], ctx[L.K_ZA] = self.values["axial_invariant"], self.values["axial_impedance"]
        self.values.update(self.linearisation(ctx, p["bit_speed_rad_s"], p["wob_N"] > 0, False,
                                              p["intrinsic_energy_Pa"], p["tob_Nm"], q, rho, m.params))
        self.values["bit_torque_time"] = -self.dt  # the steady laws: made before the first step
        self.values["motor_time"] = -self.dt
        self._read, self._x, self._out = _flat(BIT_INPUTS, BIT_OUTPUTS)

    _MOTOR = tuple(n + stage for n in ("bit_speed", "transmitted_torque", "motor_flow", "motor_density")
                   for stage in ("", "_predictor"))
    # the motor's law in the bit torque for the step that follows (PDM_NEXT_FOR_BIT): closed on
    # only where a master wires it
    _MOTOR_LAW = tuple(n + stage for n in ("bit_speed_next", "transmitted_torque_next", "bit_speed_torque_slope")
                       for stage in ("", "_predictor"))

    def predict_lagged_inputs(self, t, h):
        """The string's waves as every partner predicts them; and, with the parameter, the motor's
        answers when they are of the step before (stamped `motor_time` < t: a master that steps Bit
        beside Pdm, not after it), extrapolated from the last two received, x + h (x − x_prev) /
        h_prev (the stuck flag as it is). When those two were made in two different steps of this
        length (a master that steps Bit beside Pdm in every step, Jacobi — not the first guess of
        an iterated exchange, the answers of the step before once more) the bit's stages also
        close their torque law on the motor's law in the bit torque for this step
        (PDM_NEXT_FOR_BIT, made by the motor at the end of the step before) instead of taking the
        extrapolated speed (stages.motor_bit_speed): returns whether they do."""
        if not self.parameters["predict_lagged_inputs"]:
            return False
        v = self.values
        h_before = v.get("history.step", 0.0)
        Unit.predict_lagged_inputs(self, t, h)
        received = [v[n] for n in self._MOTOR]
        stamp = v["motor_time"]
        lagged = False
        if h_before > 0.0 and stamp + 0.5 * h <= t:
            scale = h / h_before
            for n in self._MOTOR:
                v[n] = (v[n] - v["history." + n]) * scale + v[n]
            lagged = (stamp - v.get("history.motor_time", stamp) >= 0.5 * h_before and h == h_before
                      and self.wired(self._MOTOR_LAW))
        for n, x in zip(self._MOTOR, received):
            v["history." + n] = x
        v["history.motor_time"] = stamp
        return lagged

    def _energy(self, t):
        m = self.steady.model
        return float(rock_energy(m.sched_keys, m.sched_values, m.sched_len, m.sched_kind,
                                 bool(self.parameters["follow_scenario_schedules"]),
                                 self.values["intrinsic_energy"], t, self.values["hole_depth"]))

    def step(self, t, h):
        self.check_step(t, h)
        lagged = self.predict_lagged_inputs(t, h)
        m = self.steady.model
        x = self._x
        x[:] = self._read(self.values)
        bit_step(x, m.params, m.sched_keys, m.sched_values, m.sched_len, m.sched_kind,
                 bool(self.parameters["follow_scenario_schedules"]), lagged, t, h, self._out)
        self.values.update(zip(BIT_OUTPUTS, self._out.tolist()))


# ----------------------------------------------------------------------------- system

class DrillingSystemUnit(_SolverUnit):
    """The whole monolithic system as one unit."""
    DESCRIPTION = ("Drilling system with a PDM (Tikhonov et al. 2019): string, mud, motor, bit and "
                   "drawworks (with the scenario's autodriller) in one monolithic solver.")
    VARIABLES = (
        *AUTODRILLER_PARAMETERS,
        *TOP_DRIVE_PARAMETERS,
        Var("pump_rate", "input", "m3/s", "Pump rate at the standpipe Q_g", minimum=0.0),
        Var("back_pressure", "input", "Pa", "Wellhead back-pressure P_g", minimum=0.0),
        Var("rotary_speed", "input", "rad/s", "Rotary table speed ω_g"),
        Var("control_torque_offset", "input", "N.m", "Drawworks control torque as a change from the steady brake torque"),
        Var("intrinsic_energy", "input", "Pa", "Intrinsic specific energy of the rock e", minimum=0.0),
        Var("rop", "output", "m/s", "Rate of penetration"),
        Var("srp", "output", "m/s", "Surface rate of penetration u(0)"),
        Var("hook_load", "output", "N", "Hook load T_e(0)"),
        Var("wob", "output", "N", "Weight on bit"),
        _port("bit_speed", "output"),
        _port("stator_speed", "output"),
        Var("tob", "output", "N.m", "Torque on bit"),
        Var("motor_flow_rel", "output", "1", "Relative motor flow Q̄"),
        Var("pdm_pressure_drop", "output", "Pa", "Motor pressure drop"),
        Var("standpipe_pressure", "output", "Pa", "Standpipe pressure"),
        Var("bottomhole_pressure", "output", "Pa", "Bottom-hole annulus pressure"),
        Var("surface_torque", "output", "N.m", "Surface torque"),
        Var("bit_depth", "output", "m", "Measured depth of the bit"),
        Var("depth_of_cut", "output", "m", "Depth of cut per revolution"),
        Var("top_drive_speed", "output", "rad/s", "Top speed ω(0) (the top drive's ω_td, or ω_g prescribed)"),
        Var("top_drive_motor_torque", "output", "N.m", "Top-drive motor torque T_m (prescribed: the surface torque)"),
    )
    OUTPUT_DIAG = (("rop", L.D_ROP), ("srp", L.D_SRP), ("hook_load", L.D_HOOK), ("wob", L.D_WOB),
                   ("bit_speed", L.D_BIT_SPEED), ("stator_speed", L.D_STATOR), ("tob", L.D_TOB),
                   ("motor_flow_rel", L.D_QREL), ("pdm_pressure_drop", L.D_PDM_DP),
                   ("standpipe_pressure", L.D_SPP), ("bottomhole_pressure", L.D_BHP),
                   ("surface_torque", L.D_SURF_TORQUE), ("depth_of_cut", L.D_DOC),
                   ("top_drive_speed", L.D_TOP_SPEED), ("top_drive_motor_torque", L.D_TD_TORQUE))

    def _start(self):
        self.sim = self._simulation()
        inp = self.steady.inputs
        self.values.update({
            "pump_rate": float(inp[L.IN_QG]), "back_pressure": float(inp[L.IN_PG]),
            "rotary_speed": float(inp[L.IN_OMG]),
            "control_torque_offset": float(inp[L.IN_BWG] - self.steady.control_base),
            "intrinsic_energy": float(inp[L.IN_E]),
        })
        self._publish(self.sim.last_row)

    def _simulation(self):
        """The solver this unit drives, from the steady state."""
        return Simulation(self.scenario, steady=self.steady)

    def _publish(self, row):
        _t, d, b = L.split_row(row)
        for name, k in self.OUTPUT_DIAG:
            self.values[name] = float(d[k])
        self.values["bit_depth"] = float(b[L.B_BIT_DEPTH])

    def step(self, t, h):
        n, rest = self.solver_steps(t, h)
        s = self.sim
        s.follow_schedules = bool(self.parameters["follow_scenario_schedules"])
        if not s.follow_schedules:
            s.ws.inputs[L.IN_QG] = self.values["pump_rate"]
            s.ws.inputs[L.IN_PG] = self.values["back_pressure"]
            s.ws.inputs[L.IN_OMG] = self.values["rotary_speed"]
            s.ws.inputs[L.IN_BWG] = self.steady.control_base + self.values["control_torque_offset"]
            s.ws.inputs[L.IN_E] = self.values["intrinsic_energy"]
        if n:
            s.advance(n, last_only=True)
        if rest:
            s.advance_short(rest)
        self._publish(s.last_row)

