# Ground truth of the injected faults: every configured fault (active or not yet).
# Published latched (reliable, transient local, depth 1) on topic fault_state, once at start
# and again on every change: a fault configured or removed at run time (parameter
# gearbox.faults), a fault reaching its onset, a ramp reaching full severity, a reset.
# header.stamp is the simulated time of the change (ROS time base of the other topics).
std_msgs/Header header
# Simulated time since start or reset at the change [s].
float64 sim_time_s
Fault[] faults
