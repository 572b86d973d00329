# The controller state of one device (robot, end-effector, feed drive), published latched
# on every change. The feed drive's interlocks are judged from it.
std_msgs/Header header

uint8 PIVOT_TOOL = 0
uint8 PIVOT_CAMERA = 1
uint8 PIVOT_MOVING = 2

string robot
# The robot is executing a motion (joints or pivot).
bool moving
# The hole the robot is at (0 = none).
uint32 panel
uint32 hole
# Master: pressure foot and pivot. Slave: unused.
bool clamped
float64 clamp_force_newton
# When the pressure foot last started to seat.
builtin_interfaces/Time clamp_stamp
uint8 pivot
# Slave: the anvil touches the back of the panel. Master: unused.
bool in_contact
# Feed drive: a cut is running.
bool cutting
