# The countersink measured in one telecentric image.
#
# header is copied from the image it was measured in (stamp and frame_id), so
# a measurement is matched to its image exactly.
std_msgs/Header header

# Why a measurement is not valid (reason_code); reason holds the detail.
uint8 REASON_OK = 0
uint8 REASON_BAD_ENCODING = 1
uint8 REASON_SIZE_MISMATCH = 2
uint8 REASON_BAD_SCALE = 3
uint8 REASON_BLANK = 4
uint8 REASON_SATURATED = 5
uint8 REASON_NO_HOLE = 6
uint8 REASON_HOLE_CUT_OFF = 7
uint8 REASON_MULTIPLE_HOLES = 8
uint8 REASON_BLURRED = 9
uint8 REASON_ECCENTRIC = 10
uint8 REASON_DIAMETER_OUT_OF_RANGE = 11
uint8 REASON_FIT_FAILED = 12
uint8 REASON_TIMEOUT = 13
uint8 REASON_CAPTURE_FAILED = 14

bool valid
uint8 reason_code
string reason

# Axial depth of the cone below the surface, mm:
# (top_diameter_mm - hole_diameter_mm) / (2 tan(tool_angle_deg / 2)).
float64 depth_mm
float64 top_diameter_mm
float64 hole_diameter_mm
float64 tool_angle_deg
# Centre of the countersink in the image, pixels (x right, y down).
float64 center_x_px
float64 center_y_px
# 1 - minor/major axis of the fitted top rim (0 for a circle).
float64 ellipticity
# RMS distance of the used edge points from the fitted curves, pixels.
float64 top_fit_residual_px
float64 hole_fit_residual_px
uint32 top_edge_points
uint32 hole_edge_points
# Scale the measurement used, mm per pixel.
float64 mm_per_pixel
float64 processing_time_ms
