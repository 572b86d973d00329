# What happened on one cut of a hole (the quantities of the paper's table 1).
uint8 cut
# Process target depth T_n given to the feed drive, mm.
float64 target_mm
# Nominal depth D_n of this cut, mm.
float64 nominal_mm
string record_id
bool features_valid

# Model prediction (Y-hat_n) and its standard deviations, mm: std_f_mm of the
# latent function (the one compared with the threshold), std_y_mm of a new
# observation.
bool predicted
float64 predicted_depth_mm
float64 predicted_std_f_mm
float64 predicted_std_y_mm
float64 threshold_mm
uint32 dataset_size

# Inspection requested by the algorithm (enters decisions and datasets).
bool inspected
bool inspection_valid
float64 measured_depth_mm
bool added_to_dataset

# Evaluation measurement (evaluation mode: every cut is measured, but this
# value never enters a decision or a dataset).
bool evaluated
float64 evaluation_depth_mm

# Depth error used by the procedure, E_n = Y_n - D_n, or E-hat_n when
# error_estimated is true.
float64 error_mm
bool error_estimated
