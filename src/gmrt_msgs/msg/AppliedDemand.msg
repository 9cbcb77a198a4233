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
float64 lateness            # s (wall clock), real time: the answer's arrival after the drive began its tick's interval (0: it was in before, and in lockstep)
bool late                   # real time: lateness > the deadline, one exchange interval (5 ms at 200 Hz); by definition, whatever interval it is applied from
# The deadline: a controller's answer is due one exchange interval (wall clock) after the drive began the interval of its
# tick. late == (lateness > 1 / graph.exchange_rate) in every message; each late one is a deadline miss in drive/status
# (which also counts answers that came after their tick was over: those are never applied and have no message here).
