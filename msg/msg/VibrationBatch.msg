# A batch of uniformly sampled vibration signals from the virtual sensors.
# header.stamp is the time of the FIRST sample of the batch (simulation time);
# sample k of the batch is at header.stamp + k / sample_rate_hz.
std_msgs/Header header
# Sampling rate [Hz] (default 51200).
float64 sample_rate_hz
# Running index of the first sample since the simulation started (or was reset).
# The next batch starts at first_sample_index + samples_per_channel: a jump reveals a gap.
uint64 first_sample_index
# Number of samples per channel in this batch.
uint32 samples_per_channel
# One name per channel, e.g. "housing_acc_radial_0deg".
string[] channel_names
# One TF frame id per channel (where the sensor is mounted).
string[] frame_ids
# Physical unit of each channel, e.g. "m/s^2".
string[] units
# Samples, sample-major (interleaved): data[k * channel_count + c] is sample k of channel c.
float64[] data
