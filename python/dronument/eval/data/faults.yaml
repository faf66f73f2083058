# The default fault campaign: `dronument faults` flies every scenario with `seeds` seeds in the
# church (the paper's trial 1 unless named, 3 people walking, dust), plus the nominal flights.
# Onsets are seconds after the reference's start (trial 1 is in cruise from about 8 s).
name: default
seeds: 20
people: 3
dust: 0.01
nominal: {flights: 100, gust_every: 4, gust_mps: 2.0}
scenarios:
  # Sensors.
  - name: lidar_loss
    fault: {kind: stream_loss, stream: lidar, onset_s: 14}
    expect: land
    detect: [sensor_timeout]
    deadline_s: 1.0
  - name: lidar_freeze
    fault: {kind: stream_freeze, stream: lidar, onset_s: 14}
    expect: land
    detect: [sensor_frozen]
    deadline_s: 0.5
  - name: imu_dropout
    fault: {kind: stream_loss, stream: imu, onset_s: 14, duration_s: 0.08}
    expect: land
    detect: [sensor_timeout]
    deadline_s: 0.2
  - name: imu_freeze
    fault: {kind: stream_freeze, stream: imu, onset_s: 14, duration_s: 0.08}
    expect: land
    detect: [sensor_frozen]
    deadline_s: 0.1
  - name: range_down_loss
    fault: {kind: stream_loss, stream: range_down, onset_s: 14}
    expect: warn
    detect: [sensor_timeout]
    deadline_s: 0.5
  - name: range_up_freeze
    fault: {kind: stream_freeze, stream: range_up, onset_s: 14}
    expect: warn
    detect: [sensor_frozen]
    deadline_s: 0.5
  - name: depth_blackout
    fault: {kind: stream_blank, stream: depth, onset_s: 14}
    expect: hold
    detect: [sensor_blank]
    deadline_s: 1.0
  - name: depth_freeze
    fault: {kind: stream_freeze, stream: depth, onset_s: 14}
    expect: hold
    detect: [sensor_frozen]
    deadline_s: 1.0
  # Localization.
  - name: localization_drift
    fault: {kind: estimate_drift, onset_s: 14, size: 0.1, direction: [1.0, 0.0, 0.0]}
    expect: failsafe_land
    detect: [disagreement]
    deadline_s: 11.0
  - name: kidnapping
    fault: {kind: estimate_jump, onset_s: 14, size: 2.0, direction: [1.0, 1.0, 0.0]}
    expect: failsafe_land
    detect: [disagreement, position_error, innovation, safety_area]
    deadline_s: 0.5
  # A wrong relocalization taken by every stage of the localizer (MCL agrees with it): the
  # reference is suddenly 2 m away, and the scans stop fitting the map at the fused pose.
  - name: false_fix
    fault: {kind: false_fix, onset_s: 14, size: 2.0, direction: [0.6, -0.8, 0.0]}
    expect: land
    detect: [position_error, estimate_diverged]
    deadline_s: 0.5
  - name: covariance_growth
    fault: {kind: covariance_growth, onset_s: 14, size: 0.5}
    expect: land
    detect: [covariance]
    deadline_s: 2.5
  # Battery.
  - name: battery_low
    fault: {kind: battery_soc, size: 0.305}
    expect: warn
    detect: [battery_low]
    deadline_s: 30.0
  - name: battery_critical
    fault: {kind: battery_soc, size: 0.155}
    expect: land
    detect: [battery_critical]
    deadline_s: 30.0
  - name: battery_sag
    fault: {kind: battery_sag, onset_s: 14, size: 0.1}
    expect: land
    detect: [battery_sag]
    deadline_s: 0.5
  # Safety area, obstacles, actuators.
  - name: geofence_breach
    fault: {kind: geofence, onset_s: 14, size: 0.5}
    expect: land
    detect: [height_limit]
    deadline_s: 2.0
  - name: reference_into_wall
    fault: {kind: reference_runaway, onset_s: 14, size: 1.0, direction: nearest_wall}
    expect: hold
    detect: [obstacle]
    deadline_s: 6.0
  - name: motor_thrust_loss
    fault: {kind: motor_loss, onset_s: 14, size: 0.33, rotor: 0}
    expect: land
    detect: [throttle]
    deadline_s: 4.0
  # The operator.
  - name: operator_takeover
    fault: {kind: operator_command, onset_s: 14, command: takeover}
    expect: takeover
    detect: [operator_command]
    deadline_s: 0.1
  - name: operator_land
    fault: {kind: operator_command, onset_s: 14, command: land}
    expect: land
    detect: [operator_command]
    deadline_s: 0.1
  - name: operator_link_loss
    fault: {kind: link_loss, onset_s: 14}
    expect: hold
    detect: [operator_link]
    deadline_s: 1.5
    final: return_to_takeoff
    after_s: 60.0
  - name: lidar_rate_drop
    fault: {kind: stream_rate_drop, stream: lidar, onset_s: 14, size: 0.2}
    expect: warn
    detect: [sensor_rate]
    deadline_s: 1.5
  - name: person_under
    fault: {kind: person_under, onset_s: 14}
    expect: none
