# A batch of bearing and support loads: the force (or moment) each support row carries,
# one value per row per sample, at the mesh-force rate (ground truth of the bearing loads).
# header.stamp is the time of the FIRST sample of the batch (simulation time).
std_msgs/Header header
# Rate of the samples in this batch [Hz] (the mesh-force rate).
float64 sample_rate_hz
# Running index of the first sample (at sample_rate_hz) since start or reset; the same
# index as the MeshForceBatch samples of the same instants.
uint64 first_sample_index
# Number of samples per row in this batch.
uint32 samples_per_row
# Row names: support, axis and unit, e.g. "planet1_bearing_left_radial_n" (a planet bearing
# in the planet's radial, tangential and axial axes), "ring_support_x_n" (the housing axes),
# "input_shaft_rz_n_m" (the input shaft's torque).
string[] row_names
# Unit of each row: "N" for a force, "N m" for a moment.
string[] units
# Load the body puts on its support along the row's axis [N or N m] (the support pushes back
# with the opposite; a planet bearing's radial load is positive outward), sample-major:
# load[k * row_count + r].
float64[] load
