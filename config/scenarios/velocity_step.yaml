# Velocity-loop step (seed Fig 2.26-2.28): 1 V at the test input at t = 0.5 s, DAC held at 0 V.
name: velocity_step
description: 1 V velocity step at the counter-torque card's test input (200 rpm demand), position loop off
params: ../azimuth.yaml
duration: 10.0
initial: rest
controller: none
reference: {kind: hold, position: 0.0}
test_input: {kind: velocity_step, amplitude: 1.0, t0: 0.5}      # V
wind: null
graph: {mode: lockstep, exchange_rate: 200.0, tacho_mode: linear, nodes: [plant, drive, position_loop, lqg, command_source]}
