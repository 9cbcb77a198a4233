# The seed's 1 deg position step (Fig 2.29) driven by an outside controller named `mine`
# (examples/outside_controller/g2_controller.py, started in another shell on the graph's ROS domain).
name: position_step_mine
description: 1 deg position step at t = 1 s from rest, the outside controller 'mine'
params: ../../config/azimuth.yaml
duration: 120.0
initial: rest
controller: mine
reference: {kind: step, amplitude: 0.017453292519943295, t0: 1.0}   # rad (1 deg)
test_input: {kind: zero}
wind: null
graph: {mode: lockstep, exchange_rate: 200.0, tacho_mode: linear, controllers: [position_loop, lqg, mine],
        nodes: [plant, drive, position_loop, lqg, command_source]}
