# Command source -> drive: samples of the signal at the velocity-loop test input (command/test_input),
# one chunk per controller tick, published ahead of sim time.
std_msgs/Header header      # stamp: sim time of the first sample
uint64 tick                 # 1: base-tick index the chunk starts at (stamp / base tick)
float64 dt                  # s: sample step (sim.h); sample i holds over [stamp + i dt, stamp + (i+1) dt)
float64[] samples           # V: test-input voltage (added to the DAC demand at the counter-torque card)
