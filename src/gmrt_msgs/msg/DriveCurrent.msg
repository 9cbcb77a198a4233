# Drive -> plant: the armature current waveform for one exchange interval
# [t_k, t_k + exchange period), one sample per internal step h (drive/current).
std_msgs/Header header      # stamp: sim time t_k of the interval start
uint64 step                 # 1: exchange-interval index k the waveform is for
float64 dt                  # s: sample step h of the waveform (sim.h)
float64[] current           # A: armature current of the equivalent motor (motor A of a pair), mean over each step h
float64[] current_b         # A: armature current of motor B (pair model only; empty for the equivalent motor)
