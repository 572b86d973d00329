# SIMULATOR INTERNAL: what the simulated DAQ needs to synthesise the signals of
# one cut, published by the simulated feed drive when the cut starts. A real
# cell has no such topic; nodes of the system under test never read it.
#
# header.stamp is the start of the acquisition record: the clamp segment (the
# foot seating, the trigger) that ends as the stroke starts; the DAQ streams
# the record from there.
std_msgs/Header header
string record_id
uint32 panel
uint32 hole
uint8 cut
float64 target_mm
float64 engage_depth_mm
float64 depth_mm
# Where the tool first touches material, on the drive's stroke, mm, and the
# spring-back of the cone after the cut (the tip went this much deeper), mm.
float64 contact_stroke_mm
float64 springback_mm
# Robots' pose at the hole: relative compliance, structural mode.
float64 compliance_ratio
float64 mode_frequency_hz
float64 mode_damping_ratio
# Material and panel conditions.
float64 energy_factor
float64 ae_factor
# Deliberately bad signals ("" = none): kind and channel.
string bad_signal_kind
string bad_signal_channel
uint32 signal_seed
# The cut was aborted this long after the record start, s (0 = it ran to the end).
float64 abort_after_s
