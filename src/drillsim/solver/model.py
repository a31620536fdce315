"""From a validated scenario and its well to the arrays the kernels read: per-cell constants,
per-face constants, scalar parameters, input schedules and the time step."""

import math
from dataclasses import dataclass

import numpy as np

from drillsim.physics.autodriller import MODES as AUTODRILLER_MODES
from drillsim.physics.conduit import area_coefficients, effective_wave_speed
from drillsim.physics.pdm import displacement, ideal_pressure_slope
from drillsim.physics.rheology import hb_constants, laminar_ratio_table
from drillsim.scenario import schedule_arrays
from drillsim.solver import layout as L
from drillsim.solver.layout import KIND_DEPTH, KIND_TIME, N_SCHED, S_AD_SET, S_BWG, S_E, S_OMG, S_PG, S_QG
from drillsim.well import Well, build_well

FRICTION_REGULARISATION_SPEED = 1e-4  # m/s: below this contact speed Coulomb friction is viscous


class CourantError(ValueError):
    """A requested time step breaks the Courant limit of the scheme."""


@dataclass
class Model:
    """Everything constant during a run. Arrays are contiguous float64."""
    scenario: dict
    well: Well
    cells: np.ndarray       # (N_CELL, n)
    faces: np.ndarray       # (N_FACE, n + 1)
    params: np.ndarray      # (N_PARAM,), with the friction table after it (layout P_TABLE)
    sched_keys: np.ndarray  # (N_SCHED, m)
    sched_values: np.ndarray
    sched_len: np.ndarray   # int64 (N_SCHED,)
    sched_kind: np.ndarray  # int64 (N_SCHED,)
    axial_wave_speed: float
    torsional_wave_speed: float
    max_wave_speed: float
    dt_max: float           # Courant limit K Δs_min / λ_max
    dt: float               # the step used: the largest ≤ dt_max dividing the output interval
    out_every: int

    @property
    def n_cells(self):
        return self.well.n_cells


def wave_speeds(sc):
    """(c_a, c_t) = (sqrt(E/ρ), sqrt(G/ρ)) of the steel (eqs. 43–44)."""
    e = sc["steel"]["youngs_modulus"]
    rho = sc["steel"]["density"]
    g = e / (2.0 * (1.0 + sc["steel"]["poisson_ratio"]))
    return math.sqrt(e / rho), math.sqrt(g / rho)


def build_model(sc, dt=None):
    """Arrays for the kernels. dt, when given, must respect the Courant limit."""
    well = build_well(sc)
    c_a, c_t = wave_speeds(sc)
    cells = _cell_constants(sc, well, c_a, c_t)
    faces = _face_constants(well, cells)
    params = _scalar_parameters(sc)
    _top_drive_parameters(sc["top_drive"], cells, params)
    _autodriller_parameters(sc["autodriller"], params)
    _friction_constants(sc["mud"], well, cells, params)
    params = _friction_law(sc["numerics"], sc["mud"], params)
    sched_keys, sched_values, sched_len, sched_kind = _schedules(sc)
    lam, dt_max, dt, out_every = _time_step(sc["numerics"], well, cells, c_a, c_t, dt)
    return Model(scenario=sc, well=well, cells=np.ascontiguousarray(cells),
                 faces=np.ascontiguousarray(faces), params=params, sched_keys=sched_keys,
                 sched_values=sched_values, sched_len=sched_len, sched_kind=sched_kind,
                 axial_wave_speed=c_a, torsional_wave_speed=c_t, max_wave_speed=lam,
                 dt_max=dt_max, dt=dt, out_every=out_every)


def _cell_constants(sc, well, c_a, c_t):
    """The per-cell constants (layout C_*): geometry, steel, impedances, the conduits' area
    coefficients and effective sound speeds."""
    n = well.n_cells
    steel, mud, num = sc["steel"], sc["mud"], sc["numerics"]
    shear = steel["youngs_modulus"] / (2.0 * (1.0 + steel["poisson_ratio"]))
    cells = np.zeros((L.N_CELL, n))
    cells[L.C_DS] = well.cell_length
    cells[L.C_Y] = well.tvd
    cells[L.C_COSA] = well.cos_inclination
    cells[L.C_INC] = well.inclination
    # the C library's sin, as the contact force took it per cell and stage before
    cells[L.C_SINA] = [math.sin(x) for x in well.inclination]
    cells[L.C_DINC] = well.dinc_ds
    cells[L.C_DAZI] = well.dazi_ds
    cells[L.C_API] = well.bore_area
    cells[L.C_APO] = well.pipe_outer_area
    cells[L.C_AST] = well.steel_area
    cells[L.C_AHOLE] = 0.25 * math.pi * well.hole_diameter ** 2
    cells[L.C_IP] = well.polar_moment
    cells[L.C_OD] = well.pipe_od
    cells[L.C_ID] = well.pipe_id
    cells[L.C_HOLE] = well.hole_diameter
    cells[L.C_KFR] = well.friction_factor
    cells[L.C_M0] = steel["density"] * well.steel_area
    cells[L.C_RIP] = steel["density"] * well.polar_moment
    cells[L.C_ZA] = cells[L.C_M0] * c_a
    cells[L.C_ZT] = cells[L.C_RIP] * c_t
    cells[L.C_EA] = steel["youngs_modulus"] * well.steel_area
    cells[L.C_GIP] = shear * well.polar_moment
    cells[L.C_SPLIT] = well.pipe_od / (well.pipe_od + well.hole_diameter)
    ds = cells[L.C_DS]
    cells[L.C_INV_DS] = 1.0 / ds
    cells[L.C_INV_HL, 1:] = 1.0 / (0.5 * (ds[:-1] + ds[1:]))
    cells[L.C_INV_HR, :-1] = 1.0 / (0.5 * (ds[:-1] + ds[1:]))
    cells[L.C_INV_M0] = 1.0 / cells[L.C_M0]
    cells[L.C_INV_RIP] = 1.0 / cells[L.C_RIP]
    coeffs = area_coefficients(well.pipe_id, well.pipe_od, well.hole_diameter, well.wall_shear_modulus,
                               steel["youngs_modulus"], steel["poisson_ratio"],
                               elastic=bool(num["elastic_areas"]))
    for k, row in enumerate((L.C_AI0, L.C_AIPI, L.C_AIPO, L.C_AIEPS, L.C_AO0, L.C_AOPI, L.C_AOPO, L.C_AOEPS)):
        cells[row] = coeffs[k]
    # as the kernels computed them from the scalars before: c·c and 1/(c·c), the same numbers
    c = mud["sound_speed"]
    cells[L.C_MUD_RHO0] = mud["density"]
    cells[L.C_MUD_C2] = c * c
    cells[L.C_MUD_INV_C2] = 1.0 / (c * c)
    cells[L.C_MUD_P0] = mud["reference_pressure"]
    cells[L.C_CI] = effective_wave_speed(mud["sound_speed"], mud["density"], coeffs[0], coeffs[1])
    cells[L.C_CO] = effective_wave_speed(mud["sound_speed"], mud["density"], coeffs[4], coeffs[6])
    return cells


def _face_constants(well, cells):
    """The per-face constants (layout F_*): depth and the interior faces' 1/(Z_l + Z_r)."""
    n = well.n_cells
    faces = np.zeros((L.N_FACE, n + 1))
    faces[L.F_Y] = well.face_tvd
    faces[L.F_INV_ZA, 1:-1] = 1.0 / (cells[L.C_ZA, :-1] + cells[L.C_ZA, 1:])
    faces[L.F_INV_ZT, 1:-1] = 1.0 / (cells[L.C_ZT, :-1] + cells[L.C_ZT, 1:])
    return faces


def _scalar_parameters(sc):
    """The scalar parameters (layout P_*) of mud, steel, motor, bit, drawworks and scheme."""
    mud, steel, num = sc["mud"], sc["steel"], sc["numerics"]
    pdm, bit, dw = sc["pdm"], sc["bit"], sc["drawworks"]
    params = np.zeros(L.N_PARAM)
    params[L.P_RHO0] = mud["density"]
    params[L.P_C] = mud["sound_speed"]
    params[L.P_P0] = mud["reference_pressure"]
    params[L.P_TAUY] = mud["yield_stress"]
    params[L.P_K] = mud["consistency"]
    params[L.P_N] = mud["flow_index"]
    params[L.P_G] = num["gravity"]
    params[L.P_NU] = steel["poisson_ratio"]
    params[L.P_RHOS] = steel["density"]
    params[L.P_VREG] = FRICTION_REGULARISATION_SPEED
    params[L.P_QNOM] = pdm["rated_flow"]
    params[L.P_OMI] = pdm["idle_speed"]
    params[L.P_BMAX] = pdm["stall_torque"]
    params[L.P_BETA] = pdm["nonlinearity"]
    params[L.P_JR] = pdm["rotor_inertia"]
    params[L.P_XI] = pdm["drag_coefficient"]
    kp = pdm["pressure_slope"]
    params[L.P_KP] = ideal_pressure_slope(pdm["rated_flow"], pdm["idle_speed"]) if kp is None else kp
    params[L.P_VDISP] = displacement(pdm["rated_flow"], pdm["idle_speed"])
    params[L.P_RB] = 0.5 * bit["diameter"]
    params[L.P_ZETA] = bit["cutting_ratio"]
    params[L.P_KAPPA] = bit["contact_slope"]
    params[L.P_WEAR] = bit["wear_flat_width"]
    params[L.P_MUG] = bit["wear_friction"] * bit["orientation_constant"]
    params[L.P_AN] = bit["nozzle_area"]
    params[L.P_CD] = bit["discharge_coefficient"]
    params[L.P_JW] = dw["drum_inertia"]
    params[L.P_RW] = dw["drum_radius"]
    params[L.P_TW] = dw["brake_time_constant"]
    params[L.P_BA] = dw["block_torque"]
    params[L.P_LIMITER] = L.LIMITERS[num["limiter"]]
    params[L.P_ORDER] = 2.0 if num["reconstruction"] == "muscl" else 1.0
    return params


def _top_drive_parameters(td, cells, params):
    """The top drive's parameters (layout P_TD_*); Z_t of the impedance law from the top cell's
    I_p sqrt(ρ G) (C_ZT at cell 0)."""
    params[L.P_TD_IMPEDANCE] = 1.0 if td["mode"] == "impedance" else 0.0
    params[L.P_TD_J] = td["inertia"]
    params[L.P_TD_KP] = td["kp"]
    params[L.P_TD_KI] = td["ki"]
    params[L.P_TD_TMAX] = td["torque_limit"]
    params[L.P_TD_TAU_M] = td["torque_lag"]
    params[L.P_TD_TAU_F] = 1.0 / (2.0 * math.pi * td["filter_corner_frequency"])
    params[L.P_TD_ZREF] = td["impedance_scale"] * cells[L.C_ZT, 0]


def _autodriller_parameters(ad, params):
    """The autodriller's parameters (layout P_AD_*), the gains its mode's. The off-bottom
    reference of its signal is the scenario's, else the steady state fills it
    (drillsim.steady: it needs the steady state with the bit off bottom)."""
    mode = ad["mode"]
    params[L.P_AD_MODE] = float(AUTODRILLER_MODES[mode])
    params[L.P_AD_KP] = ad[f"{mode}_kp"] if mode != "off" else 0.0
    params[L.P_AD_KI] = ad[f"{mode}_ki"] if mode != "off" else 0.0
    params[L.P_AD_PERIOD] = ad["sample_period"]
    params[L.P_AD_LIMIT] = ad["output_limit"]
    params[L.P_AD_RATE] = ad["rate_limit"]
    # NaN: to be filled by the steady state; 0 where the mode reads no off-bottom value
    given = {"wob": ad["off_bottom_hook_load"], "differential_pressure": ad["off_bottom_standpipe_pressure"]}
    reference = given.get(mode, 0.0)
    params[L.P_AD_REFERENCE] = math.nan if reference is None else reference


def _schedules(sc):
    """The surface controls' and the rock's tables as padded rows (S_* order), their lengths
    and whether each follows time or hole depth."""
    surface = sc["surface"]
    tables = [None] * N_SCHED
    tables[S_QG] = schedule_arrays(surface["pump_rate"])
    tables[S_PG] = schedule_arrays(surface["back_pressure"])
    tables[S_OMG] = schedule_arrays(surface["rotary_speed"])
    tables[S_BWG] = schedule_arrays(surface["control_torque_offset"])
    tables[S_E] = schedule_arrays(sc["formation"]["intrinsic_energy"])
    # an absent set point holds the steady state's value: drillsim.steady writes it over the NaN
    ad = sc["autodriller"]
    absent = 0.0 if ad["mode"] == "off" else math.nan
    tables[S_AD_SET] = schedule_arrays(absent if ad["set_point"] is None else ad["set_point"])
    m = max(len(t[0]) for t in tables)
    sched_keys = np.zeros((N_SCHED, m))
    sched_values = np.zeros((N_SCHED, m))
    sched_len = np.zeros(N_SCHED, dtype=np.int64)
    sched_kind = np.zeros(N_SCHED, dtype=np.int64)
    for r, (keys, values, kind) in enumerate(tables):
        sched_keys[r, :len(keys)] = keys
        sched_values[r, :len(keys)] = values
        sched_len[r] = len(keys)
        sched_kind[r] = KIND_DEPTH if kind == "depth" else KIND_TIME
    return sched_keys, sched_values, sched_len, sched_kind


def _friction_constants(mud, well, cells, params):
    """The Herschel–Bulkley constants per cell and conduit (C_HB*) and the scheme's (P_HB_*)."""
    n = well.n_cells
    # by the rheology's own kernel, so the solver's losses equal the law's
    for j in range(n):
        d_in = well.pipe_id[j]
        d_out = well.hole_diameter[j] - well.pipe_od[j]
        yt, sf, a, b, re_c = hb_constants(mud["yield_stress"], mud["flow_index"], d_in, 0.0)
        cells[L.C_HBI_YIELD, j], cells[L.C_HBI_SHEAR, j], cells[L.C_HBI_DHYD, j] = yt, sf, d_in
        yt, sf, a, b, re_c = hb_constants(mud["yield_stress"], mud["flow_index"], d_out, 1.0)
        cells[L.C_HBO_YIELD, j], cells[L.C_HBO_SHEAR, j], cells[L.C_HBO_DHYD, j] = yt, sf, d_out
    params[L.P_HB_A], params[L.P_HB_B], params[L.P_HB_REC] = a, b, re_c
    for row, value in ((L.C_HB_K, mud["consistency"]), (L.C_HB_N, mud["flow_index"]), (L.C_HB_A, a),
                       (L.C_HB_B, b), (L.C_HB_REC, re_c)):
        cells[row] = value


def _friction_law(num, mud, params):
    """params with the friction law's code (P_FRICTION) and, for the tabulated law, the mud's
    laminar-ratio table appended (from P_TABLE); the exact law keeps params at N_PARAM entries."""
    law = L.FRICTIONS[num["friction"]]
    params[L.P_FRICTION] = float(law)
    if law == L.FRICTION_EXACT:
        return params
    return np.ascontiguousarray(np.concatenate([params, laminar_ratio_table(mud["flow_index"])]))


def _time_step(num, well, cells, c_a, c_t, dt):
    """(λ, Δt_max, Δt, output every) from the Courant limit K Δs / λ; a given dt is checked."""
    fluid_speed = float(max(cells[L.C_CI].max(), cells[L.C_CO].max()))
    lam = max(c_a, c_t, fluid_speed + 10.0)  # +10 m/s: a generous bound on the mud velocity
    dt_max = num["courant"] * float(well.cell_length.min()) / lam
    interval = num["output_interval"]
    if dt is None:
        out_every = max(1, math.ceil(interval / dt_max - 1e-9))
        dt = interval / out_every
    else:
        if not dt > 0.0:
            raise CourantError(f"time step {dt!r} s: must be > 0")
        if dt > dt_max * (1.0 + 1e-12):
            raise CourantError(
                f"time step {dt:.6g} s breaks the Courant limit {dt_max:.6g} s "
                f"(K = {num['courant']}, Δs = {well.cell_length.min():.6g} m, λ = {lam:.6g} m/s)")
        out_every = max(1, round(interval / dt))
    return lam, dt_max, dt, out_every

