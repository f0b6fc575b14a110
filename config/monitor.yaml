# Parameters of the gallop_monitor node (ros__parameters). Units: SI, angles in
# degrees where the name says _deg. Every parameter is documented in doc/node.md.
# "/**/gallop_monitor" matches the node in any namespace.
/**/gallop_monitor:
  ros__parameters:
    stay_names: [seed_2c]
    stays:
      seed_2c:
        # The model: model_file (from `cable-gallop precompute`) if set, else built at
        # start from cable_file and cached ($XDG_CACHE_HOME/cable_gallop_ros/models).
        # Paths are relative to the working directory unless absolute;
        # package://cable_gallop_ros/... names a file shipped with the package.
        model_file: ""
        cable_file: package://cable_gallop_ros/config/cables/seed_2c.yaml
        chord_bearing_deg: -1.0              # -1: the model file's bearing
        lower_end: first
        # The stay's accelerometer (cable health from vibration): topic "" = none.
        accelerometer:
          topic: ""                  # sensor_msgs/msg/Imu; header stamp = sample time
          position: 0.2              # s/l from the lower anchorage
          axis_map: "+a1,+a2,+a3"    # stay direction of the sensor's x, y, z axes
          rate: 100.0                # Hz, nominal input rate
          output_rate: 2.0           # Hz, analysed samples (boxcar bins)
          window: 10800.0            # s, analysis window (3 h)
          step: 600.0                # s, between windows
          max_abs: 50.0              # m/s^2, larger readings are rejected
          max_gap: 5.0               # s, a longer silence is a gap (skipped)
          max_missing: 0.01          # largest fraction of interpolated bins
          rate_tolerance: 0.05       # largest relative deviation of the measured rate
          amplitude_limit_ratio: 0.5 # ERROR at 0.5 b zero-to-peak, WARN at 80 % of it
          design_speed: 0.0          # m/s, V_design of the damping demand; 0 = none
          tension_tolerance: 0.05    # WARN beyond 5 % (and 2 sigma) from the design
        # The stay's load cell (its force beside the vibration tension; needs the
        # accelerometer, over whose windows it is averaged): topic "" = none.
        load_cell:
          topic: ""                  # geometry_msgs/msg/WrenchStamped; stamp = sample time
          axis: x                    # the component of wrench.force that is the cable force
          anchorage: lower           # whose static tension it reads: lower or upper
          rate: 10.0                 # Hz, nominal input rate
          rate_tolerance: 0.05       # largest relative deviation of a window's rate
          stale_timeout: 5.0         # s, stale without an accepted reading
          max_force: 50000000.0      # N, larger readings are rejected
          uncertainty: 0.01          # relative standard uncertainty of its calibration
          tension_tolerance: 0.05    # WARN beyond 5 % (and 2 sigma) from the vibration
    speed_topic: wind/speed
    direction_topic: wind/direction
    input_type: Float64
    input_queue_depth: 50    # history of the best-effort input subscriptions
    sensor_poll_period: 0.02 # s, the sensor inputs taken from their queues, all together
    output_rate: 2.0         # Hz, per-stay topics and the fleet message; 0 = every pair
    direction_units: deg
    direction_convention: from
    heading_offset_deg: 0.0
    max_skew: 0.5            # s
    window: 10.0             # s
    spread_factor: 1.0
    level_source: least
    warn_utilization: 0.8
    hysteresis: 0.05
    stale_timeout: 5.0       # s
    max_input_rate: 200.0    # Hz
    speed_limit: 100.0       # m/s
    speed_conversion: factor
    speed_factor: 1.0        # the anemometer gives the reference speed V, as in the paper
    anemometer_height: 10.0  # m
    terrain_category: II
    wind_code: NTC2018
    diagnostics_period: 1.0  # s
    diagnostics_use_fqn: false  # true: statuses named /ns/gallop_monitor: stay
    record_path: ""          # MCAP file for inputs and outputs; "" = no recording
    record_flush_interval: 1.0  # s, longest time recorded data wait in memory
    hardware_id: anemometer
    health_queue_depth: 16   # accelerometer windows waiting for the analysis thread
    not_assessed_level: OK   # NOT_ASSESSED is shown, not alarmed (doc/levels.md)
