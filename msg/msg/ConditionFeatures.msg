# Condition indicators of the acceleration channels over one window (a baseline fault
# detector; formulas and sources in docs/sensors.md and src/indicators.rs).
# header.stamp is the time of the first sample of the window.
std_msgs/Header header
# Window length [s].
float64 window_s
# Mesh frequency over the window, from the input-shaft angle [Hz].
float64 mesh_frequency_hz
# Acceleration channels, one entry per channel in every per-channel array below.
string[] channel_names
# RMS [m/s^2].
float64[] rms
# Largest absolute value [m/s^2].
float64[] peak
# Peak / RMS [1].
float64[] crest_factor
# Normalised fourth moment [1] (3 for Gaussian noise).
float64[] kurtosis
# Mesh harmonics per channel (H).
uint32 mesh_harmonics
# Amplitudes at h * mesh frequency, h = 1..H [m/s^2]; channel-major: [c * H + h - 1].
float64[] mesh_harmonic_amplitudes
# Sideband energy around the first H mesh harmonics at +-1, +-2 times the sun (N f_s),
# planet (2 f_p) and ring (N f_r) fault frequencies [(m/s^2)^2].
float64[] sideband_energy_sun
float64[] sideband_energy_planet
float64[] sideband_energy_ring
# Members with a time-synchronous average (M of them), e.g. ["sun", "planet", "ring"].
string[] members
# TSA indicators, channel-major: [c * M + m]; NaN never appears (a member without a whole
# revolution in the window is left out of members).
# Revolutions averaged [1].
uint32[] revolutions
# FM0 = peak-to-peak of the TSA / sum of its mesh-harmonic amplitudes (Stewart 1977) [1].
float64[] fm0
# FM4 = kurtosis of the difference signal (Stewart 1977) [1].
float64[] fm4
# Kurtosis of the residual signal (McFadden 1987) [1].
float64[] residual_kurtosis
