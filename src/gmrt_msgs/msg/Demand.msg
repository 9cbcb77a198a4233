# Controller -> drive: the velocity demand for one controller tick
# (position_loop/demand, lqg/demand, or <controller>/demand of an external controller).
std_msgs/Header header      # stamp: sim time t of the tick the demand answers (a multiple of the controller period)
uint64 tick                 # 1: base-tick index, stamp / base tick (the finest controller grid, 50 ms by default)
float64 demand              # V: velocity demand at the DAC output (+-position_loop.dac_range; 10 V = 2000 rpm)
string controller           # name of the controller that computed it
bool active                 # true: it believed it drove the velocity loop; false: tracking the applied demand (bumpless)
