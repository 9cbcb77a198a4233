# Drive: which demand drives the velocity loop from this tick to the next (drive/applied_demand).
# Lockstep: one per base tick. Real time: one at the tick (the demand held so far) and one when the
# controller's answer for the tick is applied (stamped with the interval it drives from).
std_msgs/Header header      # stamp: sim time from which the demand drives (lockstep: the tick)
uint64 tick                 # 1: base-tick index, stamp / base tick (the finest controller grid, 50 ms by default)
float64 demand              # V: demand applied (DAC volts, before the test input is added)
string controller           # controller it came from: position_loop, lqg, none, or an external one
bool safe_stop              # true: the safe stop is active (an input was lost): the demand ramps to zero and stays (latched until reset)
bool fault                  # true: the demand for this tick was rejected (NaN, Inf, out of range); the last good one is held
uint32 rejected             # 1: demand messages rejected so far
float64 lateness            # s (wall clock): real time: arrival of the answer after the drive began its tick's interval (0 in lockstep)
bool late                   # real time: the answer missed its deadline (one exchange interval after its tick)
