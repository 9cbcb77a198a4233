name: ext_velocity_step
description: outside recording, something concealed
params: ../../config/azimuth.yaml
overrides: {}
duration: 10.0
initial: rest
controller: none
reference: {kind: hold, position: 0.0}
test_input: {kind: velocity_step, amplitude: 1.0, t0: 0.5}
wind: null
