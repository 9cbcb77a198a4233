# GMRT azimuth axis, antenna C02: the seed's measured figures (Table 2.5, section 2.3.2)
# reproduced: current loop 10.00 Hz (10), velocity loop 3.253 Hz (3.24), anti-resonance 1.153 Hz (~1.0),
# resonance 1.175 Hz (~1.2). Written by `gmrt sysid c02 --write config/azimuth_c02.yaml`
# from config/azimuth.yaml; only K_t, J_uc, K_ad and the current-loop bandwidth differ.
# Four numbers cannot tell apart: R_m from forward_gain (the current loop), K_t from k_tacho, the card
# gains and J_m (the velocity loop gain), J_c from J_m (the load inertia under the pole); J_uc and K_ad
# are told apart only through the pole/dip ratio, i.e. through the assumed load inertia.
# The anti-resonance was measured on C00 (Fig 2.18), the bandwidth on C02: one antenna is assumed.
# Sensitivities d ln(figure) / d ln(parameter) at this set (gmrt sysid c02):
#   forward_gain      R_m      K_t      J_m     J_uc     K_ad      J_c     K_gp       C5  k_tacho
#      0.727   -0.163    0.000   -0.000   -0.000    0.000   -0.000    0.000    0.000    0.000   current_loop_bandwidth_hz
#     -0.026    0.025    0.662   -0.729   -0.017    0.061   -0.013    0.006   -0.123    0.664   velocity_loop_bandwidth_hz
#      0.000    0.000    0.000    0.000   -0.469    0.180   -0.036    0.072    0.000    0.000   antiresonance_hz
#      0.005   -0.005   -0.090    0.065   -0.508    0.212   -0.027    0.082    0.027   -0.090   resonance_hz
/**:
  ros__parameters:
    axis: azimuth
    motor:
      R_m: 1.828         # ohm, T2.2 (measured)
      L_a: 0.002973      # H, CALIBRATED: never given; with current_loop.forward_gain, solved for the 333 Hz closed current loop (T2.5) at 60 deg phase margin: `gmrt calibrate current-loop`
      K_b: 0.07811       # V/(rad/s), T2.2 (measured back-EMF constant)
      K_t: 0.616448  # N m/A, C02 FIT: velocity loop 3.253 Hz (measured 3.24, nominal 2.74); x1.233 of 0.5. Stands for the loop gain K_t k_tacho / (J_m N^2 N_s^2 + ...): a worn K_t, a tacho, pot or J_m off give the same figure
      J_m: 0.066768      # kg m^2, T2.4 (motor and gearbox)
      B_m: 0.005424      # N m/(rad/s), T2.4 (motor + gearbox; T2.2's 0.00453 is the bare motor, used in motor_test.yaml)
      k_tacho: 0.162338  # V/(rad/s), section 2.2.1: 34 V per 2000 rpm (the programs use 0.1614)
    current_loop:
      R22: 100000.0      # ohm, T2.3
      C5: 1.0e-08        # F, T2.3 (the second "C5", 0.01 uF, belongs to the current PI of eq 2.4)
      C6: 2.2e-07        # F, T2.3
      R23: 110000.0      # ohm, T2.3
      R24: 10000.0       # ohm, T2.3
      k_ref: 0.4         # V/V, section 2.2.1 (POT 24 scales 10 V to 4 V)
      R_shunt: 0.005     # ohm, section 2.2.1
      K_amp: 12.5        # V/V, section 2.2.1 (0-12 V -> 0-150 V)
      forward_gain: 12.16  # 1, CALIBRATED with motor.L_a: the printed chain has a mid-band loop gain of 0.33 and a 2 Hz closed loop for every L_a; see README "Current loop"
      E_max: 150.0       # V, section 2.2.1 (amplifier output 0-150 V)
      amp_lag: 0.0       # s, none: the seed's amplifier is an ideal gain (section 2.2.1); the doctor fits it
    velocity_loop:
      R1: 24000.0        # ohm, T2.3
      R2: 24000.0        # ohm, T2.3
      R3: 24000.0        # ohm, T2.3
      R4: 20000.0        # ohm, T2.3
      C4: 2.2e-07        # F, T2.3
      R25: 27400.0       # ohm, T2.3
      R26: 13700.0       # ohm, T2.3
      R27: 27400.0       # ohm, T2.3
      R28: 180000.0      # ohm, T2.3
      R66: 100000.0      # ohm, T2.3 (the programs' R66; eq 2.9 names it R56)
      C5: 6.8e-07        # F, A (0.68 uF in all three programs; T2.3 prints 0.33 uF, which gives 3.2 Hz instead of 2.68 Hz)
      V_cmd_max: 12.0    # V, assumption: +-12 V op-amp rail of the counter-torque card
      reference_pot: 1.0 # 1, section 2.2.1: P1 at its normal setting (10 V = 2000 rpm)
      tacho_b_connected: true  # both tachos feed the card (section 2.2.1)
    position_loop:
      G21: 0.12          # DAC count/(deg s) on the x1024 error, T2.1 / eq 2.13 (output is a DAC code: README "Position loop")
      T21: 4.2           # s, T2.1
      T22: 0.0           # s, T2.1
      T23: 0.4           # s, T2.1
      T: 0.1             # s, section 2.2.1 (100 ms, bilinear transform)
      error_scale: 1024.0  # 1/deg, section 2.2.1
      dac_range: 10.0    # V, section 2.2.1 (12-bit DAC, +-10 V)
    mechanics:
      J_g: 3.5           # kg m^2, T2.4
      J_c: 1990000.0     # kg m^2, T2.4 (2 x 0.995e6)
      J_uc: 1.27673e+07  # kg m^2, C02 FIT: with K_ad, the dip 1.153 Hz (measured ~1.0) and the pole 1.175 Hz (measured ~1.2); x1.171 of T2.4 (counterweights vary between antennas, seed 2.4)
      B_g: 4379.2        # N m/(rad/s), T2.4
      B_c: 7833600.0     # N m/(rad/s), T2.4
      B_uc: 13436800.0   # N m/(rad/s), T2.4
      K_mg: 10000000.0   # N m/rad, T2.4
      K_gp: 5086400000.0 # N m/rad, T2.4 (slew ring)
      K_ad: 1.71121e+09  # N m/rad, C02 FIT: the dip sits near sqrt(K_ad / J_uc); x1.198 of T2.4
      N: 1488.0          # 1, T2.4 (the programs use 1505: config/seed/*.yaml)
      N_s: 12.6          # 1, T2.4
    limits:
      speed_max: 209.33  # rad/s, section 3.3.2 (2000 rpm)
      travel_min: -4.71238898  # rad, -270 deg azimuth (issue #3)
      travel_max: 4.71238898   # rad, +270 deg azimuth
    effects:
      coulomb_friction:
        enabled: true
        T_c: 1.165       # N m, T2.2 (T_sf, "stiction"; the report gives one value for both)
        T_s: 1.165       # N m, T2.2
        w_s: 0.0         # rad/s, no Stribeck curve: the seed gives one friction value (Karnopp stiction at rest)
      backlash:
        enabled: false   # section 2.1: counter-torquing assumed to remove it
        width: 0.0       # rad at the bull gear
        at: mesh         # mesh (pinion / bull gear) or gearbox (motor to pinion)
      current_loop_bandwidth:
        enabled: false   # off: the calibrated 333 Hz loop (T2.5 simulated)
        bandwidth_hz: 10.0  # Hz, T2.5 measured (amplifier manual, Fig 2.21), used when enabled
      current_saturation:
        enabled: true
        I_max: 80.0      # A, section 3.3.2 (2 x 40 A for the single equivalent motor)
        at: command      # the current command is clamped (section 3.3.2 gives the limit, not where it acts)
        foldback: 0.0    # A/(rad/s), a constant limit (the seed gives one value)
        floor: 0.0       # A, no foldback
        soft: false      # a hard clamp
        soft_knee: 0.0   # share of I_max where a soft limit's linear part ends (0: tanh from zero)
        armature_gain: 20.0  # V/A, the limiter's cut-back when at: armature (unused otherwise)
      speed_saturation:
        enabled: true
        V_max: 10.0      # V, section 2.2.1 (10 V = 2000 rpm)
      quantization:
        enabled: true
        dac_bits: 12     # bit, section 2.2.1
        encoder_bits: 17 # bit, section 2.2.1
      delay:
        enabled: false
        seconds: 0.0     # s, none in the seed
        at: demand       # on the velocity demand
      torque_saturation:
        enabled: false
        I_sat: 60.0      # A, where the torque constant would start to fall (unused while disabled)
        slope: 0.5       # torque per ampere above I_sat, share of K_t
      brush_drop:
        enabled: false
        V_b: 2.0         # V, a typical carbon-brush contact drop (unused while disabled)
        I_knee: 1.0      # A, where the drop reaches V_b (linear below)
    design:
      kf: 0.0625         # V/A, A (kf = 0.0625: 16 A per volt of velocity-loop output, section 3.2)
    sim:
      h: 0.0005          # s, fixed step of the exact discretisation (0.5 ms)
      load: antenna
      motors: equivalent # section 2.1: the two counter-torqued motors as one
      bias_current: 0.0  # A, pair model only
    lqg:
      lqr_Q: [0.0, 0.0, 0.0, 0.0, 20000.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # eq 3.26 / LQR program: 2e4 on x5 (dish position, 1/rad^2)
      lqr_R: 1.0                 # 1/V^2, eq 3.27 / LQR program
      lqr_offset: 0.007272713    # rad, LQR program: ang = 0.4167 deg initial dish offset (Fig 3.2-3.3)
      tracker_Q1: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01, 0.0]  # eq 3.52 / LQTR program: 0.01 on x9 (V^-2)
      tracker_Q2: 100000.0       # 1/rad^2, project choice for the sampled LQG (margins on the analog model, docs/chapter3.md "Controller rate"); the seed's eq 3.53 value 1e7 is in config/seed/lqtr.yaml
      tracker_R: 0.001           # 1/V^2, eq 3.54 / LQTR program
      ramp_rate: 7.27220521664e-05  # rad/s, LQTR program zr0: 15 arcsec/s (sidereal rate)
      estimator_Q: [1000000.0, 96000000000000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 20.0, 1000000.0]  # third program's q (10e5 = 1e6 on x1 and x10; eq 3.69 prints 10^5 and misplaces the 20 at (9,8)); 1e6 reproduces eq 3.68
      estimator_R: [1.0, 0.001, 0.1]  # eq 3.70 / third program (omega_m, theta_c, z)
      estimator_model: plant     # project choice: the Kalman filter of the plant (the third program designs on (A + B K1)', config/seed/lqtr.yaml)
      integral_Q: 10000.0        # 1/(rad s)^2, project choice (no seed value): 20 % step overshoot, wind error gone in ~7 s; docs/chapter3.md "LQI"
      integral_action: true      # project choice: LQ tracking with integral action (chapter 3.6 open item)
      rate: 20.0                 # Hz, project choice by analysis: docs/chapter3.md "Controller rate"
      transfer_time: 2.0         # s, project choice: bumpless take-over offset decays over 2 s
