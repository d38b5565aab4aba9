# Load-sharing coefficients over one evaluation window (Eq. 28 of Zhang et al. 2025).
# The instantaneous coefficient of planet n on a mesh set is its share of the set's drive-flank
# load, b_n(t) = N F+_n(t) / sum_k F+_k(t) with F+ = max(F, 0) (a mesh on its back flank carries
# no drive load), so 0 <= b_n <= N; samples whose set carries no drive load (sum <= 1 N) are
# skipped. The per-planet values below are the maximum of b_n(t) over the window, and the
# system values B are the maximum over planets. 1.0 means perfectly equal sharing.
std_msgs/Header header
# Start time of the window is header.stamp; its length [s].
float64 window_s
# Planet names, e.g. "planet1".
string[] planet_names
# Per-planet maximum coefficient over the window: sun-planet left/right, ring-planet left/right.
float64[] sun_left
float64[] sun_right
float64[] ring_left
float64[] ring_right
# Per-planet mean coefficient over the window (same order).
float64[] sun_left_mean
float64[] sun_right_mean
float64[] ring_left_mean
float64[] ring_right_mean
# System coefficients: B_s (sun-planet left), B_s' (sun-planet right),
# B_r (ring-planet left), B_r' (ring-planet right).
float64 b_s
float64 b_s_prime
float64 b_r
float64 b_r_prime
