# The orchestrator's state, published latched (TRANSIENT_LOCAL) on change.
std_msgs/Header header

uint8 IDLE = 0
uint8 MOVE_TO_HOLE = 1
uint8 CLAMP = 2
uint8 CUT = 3
uint8 UNCLAMP = 4
uint8 FEATURES = 5
uint8 PREDICT = 6
uint8 INSPECT = 7
uint8 LEARN = 8
uint8 CORRECT_TARGET = 9
uint8 TOLERANCE_CHECK = 10
uint8 THIRD_CUT = 11
uint8 NEXT_HOLE = 12
uint8 DONE = 13
uint8 PAUSED = 14
uint8 FAULT = 15
uint8 ABORTED = 16

uint8 state
string state_name
string campaign_id
uint32 panel
uint32 hole
uint8 cut
uint32 holes_done
uint32 holes_total
uint32 inspections_model1
uint32 inspections_model2
# Why the cell is in FAULT (empty otherwise).
string fault_reason
