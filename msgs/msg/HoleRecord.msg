# The complete record of one hole, published when the hole is finished.
std_msgs/Header header

uint8 VERDICT_IN_TOLERANCE = 0
uint8 VERDICT_OUT_OF_TOLERANCE_DEEP = 1
uint8 VERDICT_OUT_OF_TOLERANCE_SHALLOW = 2
uint8 VERDICT_MANUAL_INSPECTION = 3
uint8 VERDICT_FAULT = 4
uint8 VERDICT_ABORTED = 5

string campaign_id
uint32 panel
# Hole number in the panel, 1-based, and its position on the panel, mm.
uint32 hole
float64 x_mm
float64 y_mm
# Perturbation P of this hole, mm (the same for every cut).
float64 perturbation_mm
# One entry per cut performed, in order.
CutOutcome[] cuts
bool third_cut
# Final depth error E_2 (or E_3 after a third cut), mm, and whether it is
# estimated by a model rather than measured.
float64 final_error_mm
bool final_error_estimated
float64 tolerance_mm
uint8 verdict
string verdict_detail
