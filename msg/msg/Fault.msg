# One configured fault and its state (ground truth; docs/sensors.md, src/faults.rs).
# Label, e.g. "tooth_crack@sun#3".
string name
# Kind: tooth_crack, spall, missing_tooth, wear, eccentricity, pin_position_error,
# unbalance, backlash_change.
string kind
# Member carrying the fault: "sun", "ring", "planet1".."planetN".
string member
# Tooth index (0-based) for the local faults (crack, spall, missing tooth); -1 otherwise.
int32 tooth
# Configured (full) severity, unit per kind: tooth_crack fractional stiffness loss of the
# tooth [1]; missing_tooth fraction lost [1]; spall depth, wear depth, eccentricity, pin error,
# backlash change [m]; unbalance m*e [kg m].
float64 severity
# Severity in force at header.stamp (severity times the onset/ramp level), same unit.
float64 current_severity
# Onset, simulated time since start or reset [s].
float64 onset_s
# Linear ramp from 0 to full severity after the onset [s] (0 = step).
float64 ramp_s
# Whether the fault has started (simulated time >= onset).
bool active
