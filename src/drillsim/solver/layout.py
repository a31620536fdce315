"""Index constants: the layout of every array the kernels share. Nothing else lives here.

Kernels see numbers and arrays only; these names are compile-time constants to numba.
"""

# --- state U (8, n): the paper's vector of unknowns (eq. 41), θ for B/(G I_p)
V_I, M_I, V_O, M_O, U_AX, EPS, OMEGA, THETA = range(8)
N_FIELDS = 8

# --- reconstructed interface quantities (flux-like F and flow-like G per subsystem)
# fluid: (R, W) per conduit; axial: (T_e, u); torsion: (B, ω)
Q_RI, Q_WI, Q_RO, Q_WO, Q_T, Q_U, Q_B, Q_W = range(8)
N_RECON = 8

# --- auxiliary per-cell quantities (N_AUX, n) the kernels derive from U (kernels.cell_quantities)
(A_RHOI, A_RHOO, A_PI, A_PO, A_PHII, A_PHIO, A_LOSSI, A_LOSSO, A_PSI, A_PSO, A_FC, A_B,
 A_ZI, A_ZO, A_TE, A_PIL, A_PIR, A_POL, A_POR, A_PIL_STAR, A_PIR_STAR, A_POL_STAR,
 A_POR_STAR, A_INV_MI, A_INV_MO) = range(25)
# A_PIL … A_POR: reconstructed pipe/annulus pressures at the cell's left/right faces;
# A_PIL_STAR … A_POR_STAR: the same from the interface solutions (each with its own cell's mass);
# A_INV_MI, A_INV_MO: 1/m of the cell, for the face velocities W/m
N_AUX_CELL = 25
# scratch rows of the friction law over a row of cells (rheology.hb_loss_row)
A_WORK0, A_WORK1, A_WORK2 = range(N_AUX_CELL, N_AUX_CELL + 3)
N_AUX = N_AUX_CELL + 3

# --- per-cell constants (NC, n)
(C_DS, C_Y, C_COSA, C_INC, C_DINC, C_DAZI, C_API, C_APO, C_AST, C_AHOLE, C_IP, C_OD, C_ID,
 C_HOLE, C_KFR, C_M0, C_RIP, C_ZA, C_ZT, C_EA, C_GIP, C_SPLIT,
 C_AI0, C_AIPI, C_AIPO, C_AIEPS, C_AO0, C_AOPI, C_AOPO, C_AOEPS, C_CI, C_CO,
 C_HBI_YIELD, C_HBI_SHEAR, C_HBI_DHYD, C_HBO_YIELD, C_HBO_SHEAR, C_HBO_DHYD,
 C_SINA, C_INV_DS, C_INV_HL, C_INV_HR, C_INV_M0, C_INV_RIP,
 C_MUD_RHO0, C_MUD_C2, C_MUD_INV_C2, C_MUD_P0, C_HB_K, C_HB_N, C_HB_A, C_HB_B, C_HB_REC) = range(53)
N_CELL = 53
# C_SINA = sin α; C_INV_* are reciprocals the cell loops multiply by instead of dividing:
# 1/Δs, 1/h to the left and right neighbour's centre (0 in the end cells), 1/m0, 1/(ρ I_p)
# C_MUD_*: the mud's equation of state as the cell kernels read it, ρ0, c², 1/c², P0 (eq. 3): a
# row per cell, so that runs side by side (solver.ensemble) may each have their own mud; C_HB_*:
# its rheology as the friction rows read it, K, n and API RP 13D's a, b, Re_c (P_K, P_N, P_HB_*)

# --- per-face constants (NFACE, n + 1)
F_Y, F_INV_ZA, F_INV_ZT = range(3)
N_FACE = 3
# F_INV_ZA, F_INV_ZT: 1/(Z_left + Z_right) of the axial and torsional impedances at the interior
# faces (0 at the two ends)

# --- scalar parameters
(P_RHO0, P_C, P_P0, P_TAUY, P_K, P_N, P_G, P_NU, P_RHOS,
 P_VREG,
 P_QNOM, P_OMI, P_BMAX, P_BETA, P_JR, P_XI, P_KP, P_VDISP,
 P_RB, P_ZETA, P_KAPPA, P_WEAR, P_MUG, P_AN, P_CD,
 P_JW, P_RW, P_TW, P_BA,
 P_LIMITER, P_ORDER, P_HB_A, P_HB_B, P_HB_REC,
 P_TD_IMPEDANCE, P_TD_J, P_TD_KP, P_TD_KI, P_TD_TMAX, P_TD_TAU_M, P_TD_TAU_F, P_TD_ZREF,
 P_AD_MODE, P_AD_PERIOD, P_AD_KP, P_AD_KI, P_AD_LIMIT, P_AD_RATE, P_AD_REFERENCE,
 P_FRICTION) = range(50)
N_PARAM = 50
# P_TD_*: the top drive (physics.top_drive): 1 for the impedance law's ω_ref (else ω_g), J_td,
# k_p, k_i, T_max, τ_m, τ_f = 1/(2π f_c), Z_t of the impedance law
# P_AD_*: the autodriller (physics.autodriller): its mode's code (0: off), Δt_c, k_p, k_i,
# ΔB_max, r_max, and the off-bottom reference of its signal (T_hook,off or P_i,off(0))
# P_FRICTION: the friction law (numerics.friction), FRICTION_EXACT or FRICTION_TABLE. With the
# table, params has a tail after its N_PARAM entries: from P_TABLE, the laminar-ratio table of
# physics.rheology.laminar_ratio_table (s_0, 1/h, N, then 4 coefficients per interval); with the
# exact law params has exactly N_PARAM entries.
P_TABLE = N_PARAM

FRICTION_EXACT, FRICTION_TABLE = range(2)
FRICTIONS = {"exact": FRICTION_EXACT, "table": FRICTION_TABLE}

LIMITER_MINMOD, LIMITER_MC, LIMITER_SUPERBEE, LIMITER_VANLEER = range(4)
LIMITERS = {"minmod": LIMITER_MINMOD, "mc": LIMITER_MC, "superbee": LIMITER_SUPERBEE,
            "vanleer": LIMITER_VANLEER}

# --- schedule rows of the scenario's tables (what the inputs follow), and what each follows
S_QG, S_PG, S_OMG, S_BWG, S_E, S_AD_SET = range(6)
N_SCHED = 6
# S_AD_SET: the autodriller's set point y_set(t) (read at its samples, not an input)
KIND_TIME, KIND_DEPTH = 0, 1

# --- time-dependent inputs
IN_QG, IN_PG, IN_OMG, IN_BWG, IN_E = range(5)
N_INPUT = 5

# --- boundary ODE / bookkeeping state
(B_ROTOR, B_DRUM_U, B_BRAKE, B_BIT_DEPTH, B_HOLE_DEPTH, B_MOTOR_TORQUE, B_BLOCK,
 B_TD_SPEED, B_TD_INTEGRAL, B_TD_TORQUE, B_TD_FILTERED,
 B_AD_OUTPUT, B_AD_INTEGRAL, B_AD_SAMPLES, B_AD_BLOCK, B_AD_TIME) = range(16)
N_BSTATE = 16
# B_TD_*: the top drive's ω_td, integral term T_i, motor torque T_m and filtered surface torque T̄_s
# B_AD_*: the autodriller's output ΔB_wg (held between samples), its error sum Σ e Δt_c and the
# number of samples taken (the next is due at B_AD_SAMPLES Δt_c), the block position and the time
# when it last sampled (its rop mode reads the block's travel since)

# --- diagnostics of the boundary closures (what the outputs are made of)
(D_WOB, D_TOB, D_DOC, D_ROP, D_QREL, D_PDM_DP, D_NOZZLE_DP, D_STATOR, D_HOOK, D_SPP, D_BHP,
 D_SURF_TORQUE, D_ON_BOTTOM, D_SRP, D_BIT_SPEED, D_MOTOR_TORQUE, D_FLOW_OUT,
 D_TOP_SPEED, D_TD_TORQUE, D_TOP_ELEMENT_TORQUE) = range(20)
N_DIAG = 20
# D_TOP_SPEED: ω(0); D_TD_TORQUE: the top drive's motor torque T_m (a prescribed speed: T_s plus
# the element's torque); D_TOP_ELEMENT_TORQUE: the top port element's torque T_x (solver.elements)

# --- boundary face values: the fluxes a closure returns (pipe R, W; annulus R, W; T, u; B, ω)
N_FACEVAL = 8

# --- characteristic context of a boundary (what a string end exposes to its partners)
(K_CI, K_CO, K_ZI, K_ZO, K_CA, K_ZA, K_CT, K_ZT, K_AREA_IN, K_AREA_OUT, K_DEPTH, K_RHO_IN,
 K_RHO_OUT, K_CT_LAW, K_ZT_LAW) = range(15)
N_CONTEXT = 15
N_END_CONTEXT = K_CT_LAW   # the slots a string end fills (top_context, bottom_context); the rest its closure's
# K_CT_LAW, K_ZT_LAW: the top torsional characteristic (C', Z') the port's law sees through the
# port's element (solver.elements; without one, C_t and Z_t)

# --- the bit's torque law as the motor sees it: exact (from the axial characteristic) or linear
BL_LINEAR, BL_ON_BOTTOM, BL_E, BL_TOB0, BL_SLOPE, BL_OMEGA0 = range(6)
N_BITLAW = 6

# --- the nozzle law as the motor sees it: exact or linear ΔP_h ≈ dp0 + k (Q − Q0)
NZ_LINEAR, NZ_DP0, NZ_SLOPE, NZ_Q0 = range(4)
N_NOZZLE = 4

# --- boundary velocities prescribed to a string-only stepper (co-simulation): each a value at a
# reference invariant and its slope against the invariant (the partner law's admittance), so the
# string re-evaluates it against its current waves. Two sets of N_BVEL_LAW: the first closes the
# predictor stage of every Heun step, the second (offset N_BVEL_LAW) the corrector stage.
# BV_TOP_OMEGA: the top drive's ω(0) against the top torsional invariant (a TopDrive partner)
(BV_TOP_U, BV_TOP_U_SLOPE, BV_TOP_U_REF,
 BV_BOTTOM_W, BV_BOTTOM_W_SLOPE, BV_BOTTOM_W_REF,
 BV_BOTTOM_U, BV_BOTTOM_U_SLOPE, BV_BOTTOM_U_REF,
 BV_BOTTOM_OMEGA, BV_BOTTOM_OMEGA_SLOPE, BV_BOTTOM_OMEGA_REF,
 BV_TOP_OMEGA, BV_TOP_OMEGA_SLOPE, BV_TOP_OMEGA_REF) = range(15)
N_BVEL_LAW = 15
N_BVEL = 2 * N_BVEL_LAW

# --- a stepper output row: t, then the diagnostics, then the boundary state
ROW_T = 0
ROW_DIAG = 1
ROW_BSTATE = 1 + N_DIAG
N_ROW = 1 + N_DIAG + N_BSTATE


def split_row(row):
    """(t, diag, bstate) of an output row, the two blocks as views."""
    return row[ROW_T], row[ROW_DIAG:ROW_BSTATE], row[ROW_BSTATE:N_ROW]
