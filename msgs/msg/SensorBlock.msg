# One block of consecutive samples of one DAQ channel.
#
# header.stamp is the (simulated) time of data[0]; sample k was taken at
# header.stamp + k / sample_rate_hz. header.frame_id names the sensor's mount
# (for example "spindle_holder", "pressure_foot").
std_msgs/Header header

# Channel names used by the cell.
string CHANNEL_ACCEL_Z = "accel_z"
string CHANNEL_ACCEL_X = "accel_x"
string CHANNEL_AE_RMS = "ae_rms"
string CHANNEL_SPINDLE_POWER = "spindle_power"
string CHANNEL_ENCODER = "encoder"

string channel
# Physical unit of data, e.g. "m/s^2", "V", "W", "mm".
string unit
float64 sample_rate_hz
# Index of data[0] in the channel's sample count since the acquisition was
# armed: a consumer detects a lost block as a jump in this index.
uint64 first_sample_index
# Acquisition record this block belongs to (the cut being acquired, e.g.
# "p01_h07_c1"); empty while free-running.
string record_id
# The cut the record belongs to (0 while free-running).
uint32 panel
uint32 hole
uint8 cut
# True on the last block of a record.
bool end_of_record
# The input range of the channel; samples at either limit are saturated.
float32 range_min
float32 range_max
float32[] data
