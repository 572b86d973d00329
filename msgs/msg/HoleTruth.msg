# SIMULATOR TRUTH of one hole after a cut, published under sim/ for the
# camera and for evaluation only. Nodes of the system under test (inspection,
# feature extraction, GPR, orchestrator) must never subscribe to it.
std_msgs/Header header
string record_id
uint32 panel
uint32 hole
uint8 cut
# Target given to the feed drive, the depth of the cone before the cut, and
# the axial depth actually reached, mm.
float64 target_mm
float64 engage_depth_mm
float64 depth_mm
float64 top_diameter_mm
float64 hole_diameter_mm
# Error terms of the process model, mm: systematic B_i, load-dependent L_n,
# random Q_n, re-clamp N_r (depth = target + all four, unless the cut was aborted).
float64 systematic_mm
float64 load_mm
float64 random_mm
float64 reclamp_mm
bool aborted
# Whether this cut's signals were corrupted on purpose, and how.
bool bad_signal
string bad_signal_kind
