"""Index layout of the truth simulator's arrays (the compiled integrator reads them by index).

Three arrays cross into the compiled code:

* the **state** ``x`` (physical variables, SI units; see :data:`STATES`),
* the **parameter vector** ``P`` (float64, :data:`PARAMS`: every physical value and
  every effect's setting; an effect that is off has its neutral value),
* the **mode vector** (int64, :data:`CHANNELS`): the branch of each nonsmooth
  element, frozen over a step and switched at located events.

The recorded outputs (one row per recorded step) are :data:`OUTPUTS`.
Names are the seed's symbols where it has one.
"""
from __future__ import annotations

import enum

__all__ = ['STATES', 'PARAMS', 'CHANNELS', 'OUTPUTS', 'P', 'X', 'M', 'Y', 'N_STATES', 'N_PARAMS',
           'N_CHANNELS', 'N_OUTPUTS']

#: state variables (units)
STATES = (
    ('theta_m', 'rad'), ('omega_m', 'rad/s'),        # motor shaft (motor side of the gearbox)
    ('theta_g', 'rad'), ('omega_g', 'rad/s'),        # pinion (gearbox output)
    ('theta_c', 'rad'), ('omega_c', 'rad/s'),        # controlled inertia: slew ring, yoke, dish (the axis angle)
    ('theta_uc', 'rad'), ('omega_uc', 'rad/s'),      # uncontrolled inertia: quadripod and feed
    ('I_a', 'A'),                                    # armature current (eq 2.1)
    ('v_C5', 'V'), ('v_C6', 'V'),                    # MCC PI capacitor voltages (eq 2.4: C5 || (R22 + C6))
    ('v_C4a', 'V'), ('v_C4b', 'V'),                  # tacho A / B lead-network capacitor C4 (eq 2.7-2.8)
    ('v_C5v', 'V'),                                  # counter-torque card lag capacitor C5 (eq 2.9)
    ('E_lag', 'V'),                                  # amplifier output through its lag (effect; = E_a target when off)
    ('dT', 'K'),                                     # winding temperature rise (effect)
    ('theta_x', 'rad'), ('omega_x', 'rad/s'),        # motor frame on a resilient mount (out-of-library effect)
    ('theta_y', 'rad'), ('omega_y', 'rad/s'),        # an appendage on the dish with its own mode (out of library)
)

#: parameter vector entries (units); effects have neutral values when off
PARAMS = (
    # motor (eq 2.1-2.3, Table 2.2/2.4)
    'R_m', 'L_a', 'K_b', 'K_t', 'J_m', 'B_m', 'k_tacho',
    # MCC PI + SCR amplifier (eq 2.4-2.6)
    'R22', 'C5i', 'C6', 'R23', 'R24', 'k_ref', 'R_shunt', 'K_amp', 'forward_gain', 'E_max',
    # counter-torque card (eq 2.7-2.11)
    'R1', 'R2', 'R3', 'R4', 'C4', 'R25', 'R26', 'R27', 'R28', 'R66', 'C5v', 'P1', 'tacho_b',
    # mechanics (eq 3.11, Table 2.4)
    'J_g', 'J_c', 'J_uc', 'B_g', 'B_c', 'B_uc', 'K_mg', 'K_gp', 'K_ad', 'N', 'N_s',
    # limits: velocity demand (V), current-command clamp at the card output (V)
    'V_d_max', 'V_clamp',
    # motor friction: Coulomb T_c, breakaway T_s, Stribeck speed w_s (0: none), extra viscous B_x,
    # position dependence T(theta) x (1 + a sin(k theta + phi)) on the motor (0) or dish (1) angle
    'Tc_m', 'Ts_m', 'w_s', 'B_fx', 'fp_a', 'fp_k', 'fp_phi', 'fp_dish',
    # load-bearing friction on the dish (N m at the dish)
    'Tc_c', 'Ts_c',
    # dead bands: pinion/bull gear (half width rad at the bull gear, contact stiffness as a ratio to K_gp,
    # contact damping)
    'bl_gp_half', 'bl_gp_kr', 'bl_gp_C',
    # gearbox (half width rad at the gearbox output = pinion shaft; contact stiffness as a ratio to K_mg)
    'bl_mg_half', 'bl_mg_kr', 'bl_mg_C',
    # pinion / bull-gear mesh hardening with load (Hertzian contact): f = K d (1 + (d / d_h)^2) (d_h 0: linear)
    'gp_dh',
    # amplifier first-order lag (s, 0: none); amplifier dead zone (V, out of library)
    'tau_amp', 'E_dz',
    # limits beyond the card clamp: kind (0 none, 1 armature-current limiter, 2 soft limit of the
    # current command at the MCC input, 3 speed foldback at the MCC input), the limit (A), the
    # limiter gain (V/A), the soft knee (fraction of the limit), foldback slope (A per rad/s), floor (A)
    'lim_kind', 'I_lim', 'G_lim', 'soft_knee', 'fold_k', 'fold_floor',
    # in-loop delays (s): tacho feedback to the card, current command to the MCC
    'd_tacho', 'd_cmd',
    # sensors in the loop: tacho A gain factor and offset (V), MCC current-sense gain factor
    'gA_loop', 'offA_loop', 'gcs_loop',
    # winding heating: copper coefficient (1/K), thermal resistance (K/W), time constant (s; 0: off)
    'alpha_cu', 'R_th', 'tau_th',
    # brush contact drop: V_brush tanh(I / I_brush) in the armature circuit (V, A; 0: none)
    'V_brush', 'I_brush',
    # torque-constant saturation: K_t(I) = K_t / (1 + (|I|/I_sat)^p)^(1/p) (I_sat 0: off)
    'I_sat', 'kt_p',
    # out of library: cogging (N m, cycles per motor rev, phase), motor frame on a resilient mount
    # (frame inertia, mount stiffness and damping: its mode shows in the tacho and the back-EMF),
    # pinion eccentricity (transmission error, rad at the bull gear, once per pinion rev; phase)
    'cog_a', 'cog_n', 'cog_phi', 'J_x', 'K_x', 'B_x', 'ecc_a', 'ecc_phi',
    # out of library: an appendage on the dish (inertia, stiffness, damping to J_c)
    'J_y', 'K_y', 'B_y',
    # measurement set-up: 1 = velocity loop open, the demand input drives V_cmd directly
    'open_loop',
)

#: nonsmooth elements, each with a mode frozen over a step
CHANNELS = (
    'fric_m',     # motor friction: -1/+1 sliding, 0 stuck
    'fric_c',     # dish (load bearing) friction
    'clamp',      # card-output current-command clamp: -1/+1 on the limit, 0 free
    'limit',      # MCC-input limiter (soft / foldback) or armature-current limiter: -1/+1 limiting
    'rail',       # PI output on its rail (the amplifier's 150 V): -1/+1, 0 free
    'mesh_gp',    # pinion / bull-gear mesh: -1/+1 in contact, 0 in the gap
    'mesh_mg',    # gearbox mesh
    'dead_zone',  # amplifier dead zone: 0 inside, -1/+1 outside
)

#: recorded outputs, one row per recorded step
OUTPUTS = (
    'theta_c',    # rad, dish angle (the encoder's input)
    'V_tA',       # V, tacho A at its terminals (with any tacho fault)
    'V_tB',       # V, tacho B
    'I_sense',    # A, the MCC current-sense output (its gain error included)
    'V_cmd',      # V, cmd A: the counter-torque card output after its clamp
    'omega_m',    # rad/s
    'I_a',        # A, the true armature current
    'E_a',        # V, armature voltage
    'V_d',        # V, the card's demand input (DAC + test input, limited, delayed)
    'V_mcc',      # V, the current command the MCC integrates (after delay and MCC limits)
    'tau_fm',     # N m, friction torque at the motor
    'theta_m',    # rad
    'theta_g',    # rad
    'dT',         # K
)


#: integer indices by name (IntEnum: the compiled code reads them as constants), e.g. ``x[X.omega_m]``
P = enum.IntEnum('P', PARAMS, start=0)
X = enum.IntEnum('X', [s for s, _ in STATES], start=0)
M = enum.IntEnum('M', CHANNELS, start=0)
Y = enum.IntEnum('Y', OUTPUTS, start=0)
N_STATES, N_PARAMS, N_CHANNELS, N_OUTPUTS = len(STATES), len(PARAMS), len(CHANNELS), len(OUTPUTS)
