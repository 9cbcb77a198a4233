name: ext_sidereal_wind
description: outside recording, something concealed
params: ../../config/azimuth.yaml
overrides: {}
duration: 60.0
initial: tracking
controller: position_loop
reference: {kind: ramp, rate: 7.27220521664e-05}
test_input: {kind: zero}
wind: {mean_speed: 10.0, turbulence: 0.15, torque_coefficient: 1000.0, seed: 1}
