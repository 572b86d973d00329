# The feature vector of one cut, computed from its sensor signals.
std_msgs/Header header
# Acquisition record the features come from (SensorBlock.record_id).
string record_id
uint32 panel
# Hole number in the panel, 1-based.
uint32 hole
# Cut number of the hole: 1, 2 or 3.
uint8 cut
# Feature names in a stable order, and their values (same length).
string[] names
float64[] values
# False when the signals are unfit for training (dropout, saturation, flat
# channel, ...); quality_issues lists what was found.
bool signal_valid
string[] quality_issues
# Duration of the segmented cutting region, s.
float64 time_in_cut_s
