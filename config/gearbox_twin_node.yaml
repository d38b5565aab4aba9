# ROS 2 parameter file of gearbox_twin_node (pass with --params-file, as the launch file and
# launch_scripts/run_node.sh do). Everything not given here comes from the engine's embedded
# default (the paper's gearbox). Every leaf below, and every leaf of the engine configuration
# under `gearbox.` (see `gearbox_twin --print-default-config` / src/config.rs), is a ROS
# parameter: `ros2 param set /gearbox_twin gearbox.meshes.backlash_m 5e-5`.
# Run-time sets are validated (type, range, and a trial build of the model) and refused with a
# reason; structural ones (tooth counts, planet count, degrees of freedom) and time_mode are
# refused at run time.
gearbox_twin:
  ros__parameters:
    # realtime (paced to the wall clock) | fast (as fast as possible, publishes /clock) |
    # external (follows /clock published by someone else). Read-only at run time.
    time_mode: realtime
    # Header frame of the published batches.
    frame_id: gearbox_housing
    publish:
      vibration_batch_s: 0.02        # [s] one VibrationBatch per 20 ms (1024 samples at 51.2 kHz)
      mesh_force_rate_hz: 5120.0     # [Hz] mesh forces decimated from the engine sample rate
      mesh_force_batch_s: 0.02       # [s]
      load_sharing_window_s: 0.1     # [s] one LoadSharing per window
      energy_rate_hz: 10.0           # [Hz]
      joint_state_rate_hz: 50.0      # [Hz]
    realtime:
      chunk_s: 0.005                 # [s] simulated time between two looks at inputs/commands
      max_lag_s: 0.25                # [s] lag beyond which the clock is re-anchored (a "slip")
    inputs:
      max_speed_rad_s: 3000.0        # [rad/s] larger input_speed values are rejected
      max_torque_n_m: 50000.0        # [N·m] larger load_torque values are rejected
      max_rate_hz: 200.0             # [1/s] input messages per topic beyond this: flood warning
      initial_speed_rad_s: 0.0       # [rad/s] until the first input_speed message
      initial_torque_n_m: 0.0        # [N·m] until the first load_torque message
    # Engine configuration overrides (same tree as the engine's YAML config), e.g.:
    # gearbox:
    #   meshes:
    #     backlash_m: 4.0e-5
