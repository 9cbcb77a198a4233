# Every node: health and input validation (<node>/status), once per second of sim time and on change.
std_msgs/Header header      # stamp: sim time
string node                 # node name
string mode                 # lockstep or realtime
bool fault                  # true: an input was rejected since the last status
bool safe_stop              # true: an input was lost and the node is in its safe state (drive: latched until reset_safe_stop)
string[] inputs             # input topics validated by the node
uint32[] rejected           # 1: messages rejected per input (NaN, Inf, out of range, malformed); same order as inputs
string last_reason          # why the last message was rejected ('' if none)
uint64 cycles               # 1: work cycles done (exchange intervals, ticks, samples)
uint64 deadline_misses      # 1: real-time mode: cycles whose input came too late (plant: drive current; drive: demands past their deadline); 0 in lockstep
float64 max_lateness        # s: real-time mode: worst lateness of a cycle against the wall clock
string waiting_for          # lockstep: the input the node has waited for longer than 1 s wall ('' if none), e.g. 'command/test_input at 1.0500 s'
float64 waiting             # s (wall clock): how long it has waited for it
