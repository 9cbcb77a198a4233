# Wind node -> plant: wind-gust torque on the controlled inertia (wind/torque), held for `duration`.
std_msgs/Header header      # stamp: sim time the sample starts to hold
uint64 index                # 1: sample index (stamp = index x duration)
float64 duration            # s: hold time of the sample (1 / wind rate)
float64 torque              # N m: torque on the dish about the axis, k (V_mean + v) |V_mean + v|
float64 speed               # m/s: wind speed V_mean + v at the dish
