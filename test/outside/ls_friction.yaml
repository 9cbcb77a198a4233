name: ext_log_sweep
description: outside recording, something concealed
params: ../../config/azimuth.yaml
overrides: {effects.coulomb_friction.T_c: 3.0, effects.coulomb_friction.T_s: 3.4}
duration: 64.0
initial: rest
controller: none
reference: {kind: hold, position: 0.0}
test_input: {kind: log_sweep, amplitude: 0.5, f0: 0.2, fT: 5.0, T: 60.0, t0: 2.0}
wind: null
