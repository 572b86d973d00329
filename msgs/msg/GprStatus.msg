# The state of one GPR model, published latched on every change.
std_msgs/Header header
string model_name
# True once the model has been fitted and answers predictions.
bool ready
# True while a refit runs (predictions are answered from the last fit).
bool fitting
uint32 dataset_size
uint32 num_features
# Incremented on every successful fit.
uint64 model_version
string[] selected_features
float64 log_marginal_likelihood
float64 noise_std
float64 fit_time_s
builtin_interfaces/Time last_fit_stamp
string message
