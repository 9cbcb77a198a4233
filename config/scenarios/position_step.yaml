# Position-loop step response (seed Fig 2.29: 44 % overshoot, 64 s settling): 1 deg at t = 1 s (as gmrt report chapter2).
name: position_step
description: 1 deg position step at t = 1 s from rest, classical position loop
params: ../azimuth.yaml
duration: 120.0
initial: rest
controller: position_loop
reference: {kind: step, amplitude: 0.017453292519943295, t0: 1.0}   # rad (1 deg)
test_input: {kind: zero}
wind: null
graph: {mode: lockstep, exchange_rate: 200.0, tacho_mode: linear, nodes: [plant, drive, position_loop, lqg, command_source]}
