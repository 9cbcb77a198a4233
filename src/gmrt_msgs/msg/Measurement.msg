# What the axis hardware measures. Published by the plant once per plant<->drive
# exchange interval on plant/measurement (the drive's input), and the same sample
# once per base controller tick on plant/encoder (the controllers' input).
# Sample taken at sim time t = step x exchange period (header.stamp).

uint8 INTERLOCK_OVERSPEED = 1           # motor speed beyond limits.speed_max (2000 rpm): drive cut, brake on (latched)
uint8 INTERLOCK_FINAL_LIMIT_LOW = 2     # axis at the lower final limit switch (limits.travel_min): drive cut, brake on (latched)
uint8 INTERLOCK_FINAL_LIMIT_HIGH = 4    # axis at the upper final limit switch (limits.travel_max): drive cut, brake on (latched)
uint8 INTERLOCK_CURRENT_LIMIT = 8       # applied current clamped at the hardware current limit in the last interval (not latched)
uint8 INTERLOCK_INPUT_FAULT = 16        # a drive-current or wind message was rejected in the last interval (not latched)

std_msgs/Header header      # stamp: sim time of the sample (s + ns); frame_id: axis name
uint64 step                 # 1: exchange-interval index k of the sample
float64 tacho_a             # V: tachogenerator of motor A (k_tacho x motor speed; 34 V at 2000 rpm)
float64 tacho_b             # V: tachogenerator of motor B (0 when it does not feed the card)
float64 current_a           # A: armature current of motor A (MCC card current sense)
float64 current_b           # A: armature current of motor B
int64 encoder_counts        # count: absolute encoder reading of the axis angle, floor(angle / LSB), LSB = 2 pi / 2^encoder_bits
float64 encoder_angle       # rad: encoder_counts x LSB (the unquantized axis angle when quantization is off)
uint8 interlock             # 1: bit field of INTERLOCK_* (0: all clear)
