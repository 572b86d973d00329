# SIMULATOR INTERNAL: a node's hold on the simulated clock, on /clock_holds.
#
# sim_clock with real_time_factor 0 (`cell run --rtf max`) runs the clock as
# fast as the graph keeps up: it advances at once to the earliest time any
# hold names, and no further while that hold stands. A device waiting on
# simulated time holds until the end of its wait (so the clock jumps there);
# one whose output is stamped in simulated time and costs wall time to make
# (the DAQ's blocks, the camera's images) holds where its work is due, so the
# clock waits for it (back-pressure). With real_time_factor > 0 holds are
# ignored. A hold not renewed within sim_clock's hold_lease_s (wall time) is
# dropped: a holder that died cannot stop the cell's clock.

# Who holds: unique in the graph ("<node's full name>/<what>").
string holder
# The clock may not pass this simulated time while the hold stands.
builtin_interfaces/Time until
# true: the holder's hold ends (until is ignored).
bool release
