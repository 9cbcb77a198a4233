name: ext_position_step
description: outside recording, something concealed
params: ../../config/azimuth.yaml
overrides: {mechanics.J_uc: 1.4e7}
duration: 60.0
initial: rest
controller: position_loop
reference: {kind: step, amplitude: 0.0174532925, t0: 1.0}
test_input: {kind: zero}
wind: null
