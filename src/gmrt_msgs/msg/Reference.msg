# Command source -> controllers: the pointing reference at one controller tick (command/reference).
std_msgs/Header header      # stamp: sim time of the tick
uint64 tick                 # 1: base-tick index, stamp / base tick (the finest controller grid, 50 ms by default)
float64 position            # rad: axis angle reference theta_ref
