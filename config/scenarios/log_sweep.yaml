# Log sine sweep at the velocity-loop test input (seed eq 2.21-2.22, Fig 2.18-2.19): 0.2 -> 5 Hz over 120 s.
name: log_sweep
description: logarithmic sine sweep 0.5 V, f(t) = f0 beta^t from 0.2 Hz to 5 Hz over 120 s, starting at t = 2 s; DAC at 0 V
params: ../azimuth.yaml
duration: 125.0
initial: rest
controller: none
reference: {kind: hold, position: 0.0}
test_input: {kind: log_sweep, amplitude: 0.5, f0: 0.2, fT: 5.0, T: 120.0, t0: 2.0}   # V, Hz, Hz, s, s
wind: null
graph: {mode: lockstep, exchange_rate: 200.0, tacho_mode: linear, nodes: [plant, drive, position_loop, lqg, command_source]}
