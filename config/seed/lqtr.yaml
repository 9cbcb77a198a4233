# Seed LQTR and LQTR+estimator programs (Appendix A, second and third): J_uc = 8.9e6.
# The Appendix A programs' parameter set (seed report, 2009). SI units; volts where the
# hardware speaks volts. "A" = the programs; values the programs do not use keep
# config/azimuth.yaml's value and say "as azimuth.yaml".
# Contradictions with the report's tables (programs vs tables): N 1505 vs 1488 (T2.4),
# C5 0.68 uF vs 0.33 uF (T2.3), K_t 0.56 vs 0.5 (section 3.3.2), k_tacho 0.1614 vs 34 V/2000 rpm,
# J_uc 10.9e6 (LQR program, T2.4) vs 8.9e6 (LQTR and estimator programs).
/**:
  ros__parameters:
    axis: azimuth
    motor:
      R_m: 1.828         # ohm, T2.2 (measured) (as azimuth.yaml; not in the programs)
      L_a: 0.003         # H, CALIBRATED: never given; with current_loop.forward_gain, solved for the 333 Hz closed current loop (T2.5) at 60 deg phase margin: `gmrt calibrate current-loop` (as azimuth.yaml; not in the programs)
      K_b: 0.07811       # V/(rad/s), T2.2 (measured back-EMF constant) (as azimuth.yaml; not in the programs)
      K_t: 0.56              # N m/A, A: kt = 0.56
      J_m: 0.066768          # kg m^2, A: jm
      B_m: 0.005424          # N m/(rad/s), A: bm
      k_tacho: 0.1614            # V/(rad/s), A: K = 2*0.1614/R25 (both tachos on R25 = R27)
    current_loop:
      R22: 100000.0      # ohm, T2.3 (as azimuth.yaml; not in the programs)
      C5: 1.0e-08        # F, as azimuth.yaml (not in the programs; T2.3 current PI)
      C6: 2.2e-07        # F, T2.3 (as azimuth.yaml; not in the programs)
      R23: 110000.0      # ohm, T2.3 (as azimuth.yaml; not in the programs)
      R24: 10000.0       # ohm, T2.3 (as azimuth.yaml; not in the programs)
      k_ref: 0.4         # V/V, section 2.2.1 (POT 24 scales 10 V to 4 V) (as azimuth.yaml; not in the programs)
      R_shunt: 0.005     # ohm, section 2.2.1 (as azimuth.yaml; not in the programs)
      K_amp: 12.5        # V/V, section 2.2.1 (0-12 V -> 0-150 V) (as azimuth.yaml; not in the programs)
      forward_gain: 12.27  # 1, CALIBRATED with motor.L_a: the printed chain has a mid-band loop gain of 0.33 and a 2 Hz closed loop for every L_a; see README "Current loop" (as azimuth.yaml; not in the programs)
      E_max: 150.0       # V, section 2.2.1 (amplifier output 0-150 V) (as azimuth.yaml; not in the programs)
      amp_lag: 0.0       # s, none: the seed's amplifier is an ideal gain (section 2.2.1); the doctor fits it
    velocity_loop:
      R1: 24000.0        # ohm, A
      R2: 24000.0        # ohm, A
      R3: 24000.0        # ohm, A
      R4: 20000.0        # ohm, A
      C4: 2.2e-07        # F, A
      R25: 27400.0       # ohm, A
      R26: 13700.0       # ohm, A: N = 1/R26
      R27: 27400.0       # ohm, T2.3 (as azimuth.yaml; not in the programs)
      R28: 180000.0      # ohm, A
      R66: 100000.0      # ohm, A
      C5: 6.8e-07        # F, A: C5 = 0.68 uF (lag network; T2.3 prints 0.33 uF)
      V_cmd_max: 12.0    # V, assumption: +-12 V op-amp rail of the counter-torque card (as azimuth.yaml; not in the programs)
      reference_pot: 1.0 # 1, section 2.2.1: P1 at its normal setting (10 V = 2000 rpm) (as azimuth.yaml; not in the programs)
      tacho_b_connected: true  # both tachos feed the card (section 2.2.1) (as azimuth.yaml; not in the programs)
    position_loop:
      G21: 0.12          # DAC count/(deg s) on the x1024 error, T2.1 / eq 2.13 (output is a DAC code: README "Position loop") (as azimuth.yaml; not in the programs)
      T21: 4.2           # s, T2.1 (as azimuth.yaml; not in the programs)
      T22: 0.0           # s, T2.1 (as azimuth.yaml; not in the programs)
      T23: 0.4           # s, T2.1 (as azimuth.yaml; not in the programs)
      T: 0.1             # s, section 2.2.1 (100 ms, bilinear transform) (as azimuth.yaml; not in the programs)
      error_scale: 1024.0  # 1/deg, section 2.2.1 (as azimuth.yaml; not in the programs)
      dac_range: 10.0    # V, section 2.2.1 (12-bit DAC, +-10 V) (as azimuth.yaml; not in the programs)
    mechanics:
      J_g: 3.5           # kg m^2, A: jg
      J_c: 1990000.0     # kg m^2, A: jc = 2*0.995e6
      J_uc: 8900000.0    # kg m^2, A: juc = 8.9e6 (LQTR and estimator programs; T2.4 prints 10.9e6)
      B_g: 4379.2        # N m/(rad/s), A: bg
      B_c: 7833600.0     # N m/(rad/s), A: bc
      B_uc: 13436800.0   # N m/(rad/s), A: buc
      K_mg: 10000000.0   # N m/rad, A: kmg
      K_gp: 5086400000.0 # N m/rad, A: kgp
      K_ad: 1428000000.0 # N m/rad, A: kad
      N: 1505.0          # 1, A: n = 1505 (T2.4 prints 1488)
      N_s: 12.6          # 1, A: ns (the LQR program's x0 uses 12.5)
    limits:
      speed_max: 209.33  # rad/s, section 3.3.2 (2000 rpm) (as azimuth.yaml; not in the programs)
      travel_min: -4.71238898  # rad, -270 deg azimuth (issue #3) (as azimuth.yaml; not in the programs)
      travel_max: 4.71238898   # rad, +270 deg azimuth (as azimuth.yaml; not in the programs)
    effects:
      coulomb_friction:
        enabled: true
        T_c: 1.165       # N m, T2.2 (T_sf, "stiction"; the report gives one value for both) (as azimuth.yaml; not in the programs)
        T_s: 1.165       # N m, T2.2 (as azimuth.yaml; not in the programs)
        w_s: 0.0         # rad/s, no Stribeck curve: the seed gives one friction value (Karnopp stiction at rest)
      backlash:
        enabled: false   # section 2.1: counter-torquing assumed to remove it (as azimuth.yaml; not in the programs)
        width: 0.0       # rad at the bull gear (as azimuth.yaml; not in the programs)
        at: mesh         # mesh (pinion / bull gear) or gearbox (motor to pinion)
      current_loop_bandwidth:
        enabled: false   # off: the calibrated 333 Hz loop (T2.5 simulated) (as azimuth.yaml; not in the programs)
        bandwidth_hz: 10.0  # Hz, T2.5 measured (amplifier manual, Fig 2.21), used when enabled (as azimuth.yaml; not in the programs)
      current_saturation:
        enabled: true
        I_max: 80.0      # A, section 3.3.2 (2 x 40 A for the single equivalent motor) (as azimuth.yaml; not in the programs)
        at: command      # the current command is clamped (section 3.3.2 gives the limit, not where it acts)
        foldback: 0.0    # A/(rad/s), a constant limit (the seed gives one value)
        floor: 0.0       # A, no foldback
        soft: false      # a hard clamp
        soft_knee: 0.0   # share of I_max where a soft limit's linear part ends (0: tanh from zero)
        armature_gain: 20.0  # V/A, the limiter's cut-back when at: armature (unused otherwise)
      speed_saturation:
        enabled: true
        V_max: 10.0      # V, section 2.2.1 (10 V = 2000 rpm) (as azimuth.yaml; not in the programs)
      quantization:
        enabled: true
        dac_bits: 12     # bit, section 2.2.1 (as azimuth.yaml; not in the programs)
        encoder_bits: 17 # bit, section 2.2.1 (as azimuth.yaml; not in the programs)
      delay:
        enabled: false
        seconds: 0.0     # s, none in the seed (as azimuth.yaml; not in the programs)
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
      kf: 0.0625         # V/A, A: kf
    sim:
      h: 0.0005          # s, fixed step of the exact discretisation (0.5 ms) (as azimuth.yaml; not in the programs)
      load: antenna
      motors: equivalent # section 2.1: the two counter-torqued motors as one (as azimuth.yaml; not in the programs)
      bias_current: 0.0  # A, pair model only (as azimuth.yaml; not in the programs)
    lqg:
      lqr_Q: [0.0, 0.0, 0.0, 0.0, 20000.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # eq 3.26 / LQR program: 2e4 on x5 (dish position, 1/rad^2)
      lqr_R: 1.0                 # 1/V^2, eq 3.27 / LQR program
      lqr_offset: 0.007272713    # rad, LQR program: ang = 0.4167 deg initial dish offset (Fig 3.2-3.3)
      tracker_Q1: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01, 0.0]  # eq 3.52 / LQTR program: 0.01 on x9 (V^-2)
      tracker_Q2: 10000000.0     # 1/rad^2, eq 3.53 / LQTR program
      tracker_R: 0.001           # 1/V^2, eq 3.54 / LQTR program
      ramp_rate: 7.27220521664e-05  # rad/s, LQTR program zr0: 15 arcsec/s (sidereal rate)
      estimator_Q: [1000000.0, 96000000000000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 20.0, 1000000.0]  # third program's q (10e5 = 1e6 on x1 and x10; eq 3.69 prints 10^5 and misplaces the 20 at (9,8)); 1e6 reproduces eq 3.68
      estimator_R: [1.0, 0.001, 0.1]  # eq 3.70 / third program (omega_m, theta_c, z)
      estimator_model: closed_loop  # third program: [k,P] = lqr((a+b*k1)', c', q, r)
      integral_Q: 10000.0        # 1/(rad s)^2, project choice (the seed has no integral action): as azimuth.yaml, docs/chapter3.md "LQI"
      integral_action: false     # the seed's tracker has none (section 3.6)
      rate: 20.0                 # Hz, project choice (the seed has no sampled controller): as azimuth.yaml; at the servo computer's 10 Hz the seed's weights leave 2 deg phase margin (docs/chapter3.md)
      transfer_time: 2.0         # s, project choice: bumpless take-over offset decays over 2 s
