# Drive: the state of the counter-torque card, MCC card, amplifier and armature (drive/state),
# at the state rate and at every controller tick (the LQG estimator reads z).
std_msgs/Header header      # stamp: sim time of the sample
uint64 step                 # 1: exchange-interval index
float64 demand              # V: velocity-loop input in the last step h (DAC demand + test input, limited, delayed)
float64 v_cmd               # V: current command (counter-torque card output, after the clamp)
float64 e_a                 # V: armature voltage (SCR amplifier output)
float64 i_a                 # A: armature current
float64 v5                  # V: MCC PI capacitor C5 voltage (PI output)
float64 v6                  # V: MCC PI capacitor C6 voltage
float64 w                   # V: tacho lead-network state
float64 z                   # V: lag-network state (x9 of the LQG design model)
bool clamped                # true: current command on its limit in the last step
bool saturated              # true: amplifier on +-E_max in the last step
bool safe_stop              # true: demand ramping to zero after an input went silent
