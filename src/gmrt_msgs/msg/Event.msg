# Every node -> events: what happened, as it happens (printed, recorded and summarised by gmrt up).
std_msgs/Header header      # stamp: sim time of the event
string node                 # node that saw it
string kind                 # safe_stop | safe_stop_reset | input_lost | rejected | late_demand | interlock | interlock_reset | stall | controller_swap
string severity             # info (a late demand in real time, a limit hit, a reset) | fault (a rejected input) | safety (safe stop, lost input, interlock): fault and safety fail the run
string topic                # the input concerned ('' if none)
string reason               # one line: what and why, with the fix where there is one
uint32 count                # 1: occurrences this event stands for (rejections and late demands are summed, one event per second of sim time)
