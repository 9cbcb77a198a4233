# Drive: which demand drives the velocity loop from this tick to the next (drive/applied_demand).
std_msgs/Header header      # stamp: sim time of the tick
uint64 tick                 # 1: base-tick index, stamp / base tick (the finest controller grid, 50 ms by default)
float64 demand              # V: demand applied (DAC volts, before the test input is added)
string controller           # controller it came from: position_loop, lqg, none, or an external one
bool safe_stop              # true: an input went silent; the demand is ramping to zero
bool fault                  # true: the demand for this tick was rejected (NaN, Inf, out of range); the last good one is held
uint32 rejected             # 1: demand messages rejected so far
