"""Surface-control co-simulation units: the autodriller as an FMU of its own (MODEL.md §12).

The unit runs the solver's own sampled law (drillsim.solver.ports.autodriller_samples) on the
signals it receives, so the co-simulated controller and the monolithic one take the same samples
from the same values: at each doStep from t it takes the samples due by t from its inputs (the
partners' outputs at t) and holds the new control torque offset through the step. A master that
steps it before the drawworks (the coordinator's Gauss–Seidel and iterative algorithms step
foreign FMUs first) reproduces the monolithic timing; under Jacobi the offset reaches the
drawworks one communication step later.
"""

import numpy as np

from drillsim.cosim.units import AUTODRILLER_PARAMETERS, Unit, UnitError, Var
from drillsim.solver import layout as L
from drillsim.solver.ports import autodriller_samples
from drillsim.steady import SteadyStateError, off_bottom_scenario, steady_state

#: The set-point input of each mode, in the mode's unit.
SET_POINT_INPUTS = {"wob": "wob_set_point", "differential_pressure": "differential_pressure_set_point",
                    "rop": "rop_set_point"}


class AutodrillerUnit(Unit):
    """A digital PI that sets the drawworks' control torque offset from the hook load, the
    standpipe pressure or the block speed."""
    DESCRIPTION = ("Autodriller: a digital PI on the drawworks control torque holding the WOB estimated "
                   "at the surface, the motor's differential pressure or the block speed.")
    VARIABLES = (
        *AUTODRILLER_PARAMETERS,
        Var("hook_load", "input", "N", "Hook load T_e(0) (the drawworks')"),
        Var("standpipe_pressure", "input", "Pa", "Standpipe pressure P_i(0)", minimum=0.0),
        Var("surface_velocity", "input", "m/s", "Block (drum) speed u(0), down + (the rop mode's first sample)"),
        Var("block_position", "input", "m",
            "Travelling-block displacement since the start, down + (the rop mode reads its travel per sample)"),
        Var("wob_set_point", "input", "N",
            "WOB set point of the wob mode (without follow_scenario_schedules; else the scenario's)", minimum=0.0),
        Var("differential_pressure_set_point", "input", "Pa",
            "Differential-pressure set point of the differential_pressure mode (likewise)", minimum=0.0),
        Var("rop_set_point", "input", "m/s", "Block-speed set point of the rop mode (likewise)", minimum=0.0),
        Var("control_torque_offset", "output", "N.m",
            "ΔB_wg: the control torque the drawworks adds to its own (held between samples)"),
        Var("wob_estimate", "output", "N", "WOB as the rig estimates it: off-bottom hook load − hook load"),
        Var("differential_pressure", "output", "Pa", "Standpipe pressure above its off-bottom value"),
    )
    #: An input more than one unit outputs, and the unit it is taken from (drillsim.cosim.system).
    INPUT_SOURCES = {"hook_load": "DrawworksUnit"}
    #: The sampled law's state among the named values (carried by the FMU state), by slot.
    _STATE = {"state.output": L.B_AD_OUTPUT, "state.integral": L.B_AD_INTEGRAL, "state.samples": L.B_AD_SAMPLES,
              "state.block": L.B_AD_BLOCK, "state.time": L.B_AD_TIME}

    def _start(self):
        st = self.steady
        m = st.model
        p = st.point
        mode = self.scenario["autodriller"]["mode"]
        try:
            off = steady_state(off_bottom_scenario(self.scenario)).point
        except SteadyStateError as err:
            raise UnitError(f"the off-bottom steady state: {err}") from None
        self.references = (p.get("off_bottom_hook_load_N", off["hook_load_N"]),
                           p.get("off_bottom_standpipe_pressure_Pa", off["standpipe_pressure_Pa"]))
        self.mode = mode
        self._bstate = np.zeros(L.N_BSTATE)
        self._diag = np.zeros(L.N_DIAG)
        # without the scenario's schedules the set point is one constant row: the input's
        self._held = (np.zeros((L.N_SCHED, 1)), np.zeros((L.N_SCHED, 1)), np.ones(L.N_SCHED, dtype=np.int64))
        hook, spp, rop = p["hook_load_N"], p["standpipe_pressure_Pa"], p["rop_m_per_s"]
        signals = {"wob": self.references[0] - hook, "differential_pressure": spp - self.references[1],
                   "rop": rop}
        self.values.update({
            "hook_load": hook, "standpipe_pressure": spp, "surface_velocity": rop, "block_position": 0.0,
            **{name: self._set_point(m, k, signals[k]) for k, name in SET_POINT_INPUTS.items()},
            "control_torque_offset": 0.0,
            "wob_estimate": signals["wob"], "differential_pressure": signals["differential_pressure"],
            **dict.fromkeys(self._STATE, 0.0),
        })

    def _set_point(self, model, mode, steady_signal):
        """The start value of a mode's set-point input: the scenario's set point at t = 0 for the
        active mode, the steady state's signal for the others."""
        if mode != self.mode:
            return float(steady_signal)
        return float(model.sched_values[L.S_AD_SET, 0])

    def step(self, t, h):
        self.check_step(t, h)
        v = self.values
        m = self.steady.model
        d, b = self._diag, self._bstate
        d[L.D_HOOK], d[L.D_SPP], d[L.D_SRP] = v["hook_load"], v["standpipe_pressure"], v["surface_velocity"]
        b[L.B_BLOCK] = v["block_position"]
        for name, k in self._STATE.items():
            b[k] = v[name]
        if self.parameters["follow_scenario_schedules"] or self.mode == "off":
            keys, values, lengths = m.sched_keys, m.sched_values, m.sched_len
        else:
            keys, values, lengths = self._held
            values[L.S_AD_SET, 0] = v[SET_POINT_INPUTS[self.mode]]
        autodriller_samples(t, self.dt, b, d, m.params, keys, values, lengths)
        for name, k in self._STATE.items():
            v[name] = float(b[k])
        v["control_torque_offset"] = v["state.output"]
        v["wob_estimate"] = self.references[0] - v["hook_load"]
        v["differential_pressure"] = v["standpipe_pressure"] - self.references[1]


