# A batch of gear mesh forces, one value per mesh per sample.
# header.stamp is the time of the FIRST sample of the batch (simulation time).
uint8 CONTACT_SEPARATED = 0   # |deflection| within the backlash: no tooth contact
uint8 CONTACT_DRIVE = 1       # contact on the working (drive) flank
uint8 CONTACT_BACK = 2        # contact on the back (coast) flank beyond the backlash
std_msgs/Header header
# Rate of the samples in this batch [Hz].
float64 sample_rate_hz
# Running index of the first sample (at sample_rate_hz) since start or reset.
uint64 first_sample_index
# Number of samples per mesh in this batch.
uint32 samples_per_mesh
# Mesh names, e.g. "sun_planet1_left", "ring_planet1_right".
string[] mesh_names
# Normal mesh force along the line of action [N], positive on the drive flank,
# sample-major: force_n[k * mesh_count + m].
float64[] force_n
# Mesh deflection along the line of action including transmission error [m], sample-major.
float64[] deflection_m
# Contact state per mesh and sample (CONTACT_* constants), sample-major.
uint8[] contact_state
