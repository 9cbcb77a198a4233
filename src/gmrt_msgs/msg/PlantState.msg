# Plant: the full state for analysis (plant/state), at the state rate.
std_msgs/Header header      # stamp: sim time of the sample
uint64 step                 # 1: exchange-interval index
float64 theta_m             # rad: motor angle (motor side of the gearbox)
float64 omega_m             # rad/s: motor speed
float64 theta_g             # rad: pinion angle
float64 omega_g             # rad/s: pinion speed
float64 theta_c             # rad: controlled inertia (dish) angle = axis angle
float64 omega_c             # rad/s: controlled inertia speed
float64 theta_uc            # rad: uncontrolled inertia (quadripod, feed) angle
float64 omega_uc            # rad/s: uncontrolled inertia speed
float64 current             # A: applied armature current (after the hardware limit) in the last step h
float64 tau_friction        # N m: motor friction torque in the last step h
float64 tau_wind            # N m: wind torque in the last step h
float64 delta_mesh          # rad: pinion / bull-gear mesh twist
bool in_gap                 # true: inside the backlash dead band
uint8 interlock             # 1: Measurement.INTERLOCK_* bit field
