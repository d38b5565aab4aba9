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
      mesh_force_batch_s: 0.01       # [s] short: a load change shows within ~30 ms
      energy_rate_hz: 10.0           # [Hz]
      joint_state_rate_hz: 50.0      # [Hz]
      features_window_s: 1.0         # [s] one `features` message (condition indicators) per window
    realtime:
      chunk_s: 0.005                 # [s] simulated time between two looks at inputs/commands
      max_lag_s: 0.25                # [s] lag beyond which the clock is re-anchored (a "slip")
      # [s] compute this far ahead of the wall clock; data is still published only when it has
      # happened, so physics stalls shorter than this (preemption, a stolen vCPU) delay nothing.
      # Costs the same in input-to-output latency. 0: compute at the deadline.
      lead_s: 0.02
      # 0: normal scheduling. 1-99: the physics thread runs under SCHED_FIFO at this priority
      # (needs root or CAP_SYS_NICE, else a warning and normal scheduling). It keeps real time
      # on a busy machine (measured: 44 -> 3 overruns in 5 min beside other load; four
      # gearboxes on 2 cores keep RTF 1.0 only with it). Off by default: with several nodes
      # under SCHED_FIFO their DDS threads starved an ordinary rclpy peer until it missed
      # discovery, and real-time priority should be the operator's choice.
      sched_fifo_priority: 0
      # Lock the process's pages in RAM at start (mlockall MCL_CURRENT; needs CAP_IPC_LOCK or
      # `ulimit -l`, else a warning), so that code the kernel pages out cannot stall the
      # physics thread when it next runs. Opt-in: on this machine no stall was traced to paging
      # (measured with and without, docs/ros_node.md).
      lock_memory: false
    inputs:
      max_rate_hz: 200.0             # [1/s] input messages per topic beyond this: flood warning
    # Engine configuration (same tree as config/default_gearbox.yaml, whose values stand
    # behind everything not given here). The node starts at gearbox.operating's speed and
    # torque; input_speed / load_torque messages beyond operating.max_* are rejected, and so
    # are negative ones. The load-sharing window is gearbox.outputs.load_sharing_window_s.
    gearbox:
      solver:
        # The live node keeps a fixed cost per step so that it keeps pace at any load:
        # contact-event location (the offline default, since issue 13 with the local
        # correction) still costs about 6.6x at 1 % load (182k instructions per sample against
        # 27.6k; the engine alone at RTF 1.07 on one core of a 2-vCPU AMD EPYC, docs/solver.md),
        # which would put the node behind real time there. Settable at run time (ros2 param set) for accurate
        # light-load impacts; the node then warns with the expected real-time factor and
        # reports the cause in /diagnostics (docs/ros_node.md "Real-time budget").
        locate_contact_events: false
      operating:
        input_speed_rpm: 9000.0      # [rpm] at start (paper Table 4)
        load_torque_n_m: 9840.0      # [N·m] at start (paper Table 4, rated)
        max_input_speed_rad_s: 2100.0
        max_load_torque_n_m: 50000.0
      meshes:
        sun_planet:
          backlash_m: 200.0e-6       # [m] settable at run time
        ring_planet:
          backlash_m: 200.0e-6
