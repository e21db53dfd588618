# The flight-stack settings as MAVLink parameters (parameter microservice, issue 4). The
# controller file's values are declared, with their MAVLink names, once each in
# flightstack/control/tunables.py; they come first in the parameter table, these after them.
#
# Each entry binds a MAVLink name (upper case, at most 16 characters) to a key of the controller
# file (file: controller) or of the flight-stack settings file (file: stack), an element of an
# array key (index), with its type (REAL32, or INT32 for counts and choices: a whole number, for a
# choice the index in the schema's list; on the wire every parameter is a MAVLink REAL32, see
# flightstack/gcs/param_protocol.py), unit, range [min, max] and a one-line description. A PARAM_SET
# outside the range, non-finite, not a whole number for an INT32 entry, not REAL32, of a read_only
# entry, or of a locked_in_flight entry while armed is refused. The order here is the parameter
# index; it is fixed while running.
# The airframe, sensors and scenario files describe the simulated world, not the vehicle's
# autopilot, and have no MAVLink parameters.
parameters:
  - {name: "EST_ATT_GAIN", file: "stack", key: "estimator.mocap_attitude_gain", type: "REAL32", unit: "", min: 0.0, max: 1.0, description: "share of the mocap attitude error corrected per frame"}
  - {name: "EST_POS_GAIN", file: "stack", key: "estimator.mocap_position_gain", type: "REAL32", unit: "", min: 0.0, max: 1.0, description: "share of the mocap position error corrected per frame"}
  - {name: "EST_VEL_GAIN", file: "stack", key: "estimator.mocap_velocity_gain", type: "REAL32", unit: "1/s", min: 0.0, max: 1000.0, description: "velocity correction per metre of position error and frame"}
  - {name: "EST_BIAS_GAIN", file: "stack", key: "estimator.gyro_bias_gain", type: "REAL32", unit: "", min: 0.0, max: 1.0, description: "gyro bias correction per rad of attitude error and frame"}
  - {name: "EST_HISTORY_S", file: "stack", key: "estimator.history_s", type: "REAL32", unit: "s", min: 0.05, max: 10.0, description: "state history kept for delayed mocap", read_only: true}
  - {name: "EST_ACT_GAIN", file: "stack", key: "estimator.actuator_model_gain", type: "REAL32", unit: "", min: 0.0, max: 1.0, description: "u_act += gain (u_cmd - u_act) per tick without ESC telemetry (Paparazzi 0.08)"}
  - {name: "EST_ESC_TIMEOUT", file: "stack", key: "estimator.esc_timeout_s", type: "REAL32", unit: "s", min: 0.001, max: 10.0, description: "ESC telemetry older than this: actuator model"}
  - {name: "FS_MOCAP_TIMEOUT", file: "stack", key: "failsafe.mocap_timeout_s", type: "REAL32", unit: "s", min: 0.01, max: 60.0, description: "mocap older than this: FAILSAFE", locked_in_flight: true}
  - {name: "FS_DESCENT_RATE", file: "stack", key: "failsafe.descent_rate_m_s", type: "REAL32", unit: "m/s", min: 0.1, max: 10.0, description: "FAILSAFE descent rate (Paparazzi 1.5 m/s)", locked_in_flight: true}
  - {name: "FS_LANDED_RATIO", file: "stack", key: "failsafe.landed_thrust_ratio", type: "REAL32", unit: "", min: 0.0, max: 1.0, description: "T_c/m below ratio x g for landed_time_s in FAILSAFE: landed", locked_in_flight: true}
  - {name: "FS_LANDED_TIME", file: "stack", key: "failsafe.landed_time_s", type: "REAL32", unit: "s", min: 0.01, max: 10.0, description: "FAILSAFE/LAND: thrust below the ratio this long: landed", locked_in_flight: true}
  - {name: "FS_LAND_MARGIN", file: "stack", key: "failsafe.landing_margin_s", type: "REAL32", unit: "s", min: 0.0, max: 60.0, description: "FAILSAFE: motors idle this long after the descent from the failsafe height should have ended", locked_in_flight: true}
  - {name: "FS_IMU_TIMEOUT", file: "stack", key: "failsafe.imu_timeout_s", type: "REAL32", unit: "s", min: 0.001, max: 10.0, description: "real time: no HIL_SENSOR for this long: motors safe", locked_in_flight: true}
  - {name: "FS_PLANT_TIMEOUT", file: "stack", key: "failsafe.plant_timeout_s", type: "REAL32", unit: "s", min: 0.1, max: 600.0, description: "no message from the plant for this long: stop", locked_in_flight: true}
  - {name: "FS_STALL", file: "stack", key: "failsafe.stall_s", type: "REAL32", unit: "s", min: 0.005, max: 60.0, description: "real time: a loop gap longer than this is a stall (an event)", locked_in_flight: true}
  - {name: "ARM_MAX_HEIGHT", file: "stack", key: "arming.max_ground_height_m", type: "REAL32", unit: "m", min: 0.0, max: 0.5, description: "pre-arm: estimated height at most this (on the ground)", locked_in_flight: true}
  - {name: "ARM_MAX_SPEED", file: "stack", key: "arming.max_ground_speed_m_s", type: "REAL32", unit: "m/s", min: 0.0, max: 1.0, description: "pre-arm: estimated speed at most this", locked_in_flight: true}
  - {name: "ARM_AUTO_DISARM", file: "stack", key: "arming.auto_disarm_s", type: "REAL32", unit: "s", min: 0.0, max: 600.0, description: "LANDED for this long: disarm (0: never)", locked_in_flight: true}
  - {name: "POS_KP_XY", file: "stack", key: "position_control.k_p_xy", type: "REAL32", unit: "1/s^2", min: 0.0, max: 50.0, description: "horizontal position gain"}
  - {name: "POS_KD_XY", file: "stack", key: "position_control.k_d_xy", type: "REAL32", unit: "1/s", min: 0.01, max: 50.0, description: "horizontal velocity gain"}
  - {name: "POS_MAX_SPEED", file: "stack", key: "position_control.max_speed_m_s", type: "REAL32", unit: "m/s", min: 0.05, max: 10.0, description: "horizontal speed the position error may ask for"}
  - {name: "POS_MAX_TILT", file: "stack", key: "position_control.max_tilt_deg", type: "REAL32", unit: "deg", min: 1.0, max: 45.0, description: "tilt command limit of the position loop"}
  - {name: "POS_MAX_CLIMB", file: "stack", key: "position_control.max_climb_m_s", type: "REAL32", unit: "m/s", min: 0.05, max: 5.0, description: "take-off climb rate; climb rate of a full-scale thrust setpoint"}
  - {name: "POS_TAKEOFF_H", file: "stack", key: "position_control.takeoff_height_m", type: "REAL32", unit: "m", min: 0.2, max: 10.0, description: "MAV_CMD_NAV_TAKEOFF height when its param7 is 0 or NaN"}
  - {name: "POS_LAND_RATE", file: "stack", key: "position_control.land_descent_m_s", type: "REAL32", unit: "m/s", min: 0.05, max: 5.0, description: "LAND mode descent rate"}
  - {name: "OFB_TIMEOUT", file: "stack", key: "offboard.timeout_s", type: "REAL32", unit: "s", min: 0.02, max: 60.0, description: "no offboard setpoint for this long: hold position", locked_in_flight: true}
  - {name: "OFB_HOLD", file: "stack", key: "offboard.hold_s", type: "REAL32", unit: "s", min: 0.0, max: 600.0, description: "then, after holding this long: land", locked_in_flight: true}
  - {name: "RT_POLL_S", file: "stack", key: "stack.realtime_poll_s", type: "REAL32", unit: "s", min: 0.0, max: 0.1, description: "real time: poll for the next IMU sample from this long before it is due"}
  - {name: "IN_PLANT_PKTS", file: "stack", key: "input.plant_max_packets", type: "INT32", unit: "", min: 16, max: 4096, description: "plant link: packets handled per read at most, the rest dropped", locked_in_flight: true}
  - {name: "IN_PLANT_S", file: "stack", key: "input.plant_max_s", type: "REAL32", unit: "s", min: 0.00001, max: 0.001, description: "real time, plant link: no datagram started after this long in a pass", locked_in_flight: true}
  - {name: "IN_GCS_PKTS", file: "stack", key: "input.gcs_max_packets", type: "INT32", unit: "", min: 1, max: 4096, description: "ground-station link: packets handled per tick at most, the rest dropped", locked_in_flight: true}
  - {name: "IN_GCS_S", file: "stack", key: "input.gcs_max_s", type: "REAL32", unit: "s", min: 0.00001, max: 0.001, description: "ground-station link, real time: nothing more read or handled in a tick after this long", locked_in_flight: true}
  - {name: "LOOP_RATE_HZ", file: "stack", key: "stack.loop_rate_hz", type: "REAL32", unit: "Hz", min: 10.0, max: 10000.0, description: "control loop rate (Paparazzi PERIODIC_FREQUENCY)", read_only: true}
  - {name: "OFB_MAX_TILT", file: "stack", key: "offboard.max_tilt_deg", type: "REAL32", unit: "deg", min: 1.0, max: 80.0, description: "attitude targets tilted more than this are refused (PX4 MPC_MAN_TILT_MAX)", locked_in_flight: true}
  - {name: "GF_MAX_HOR_DIST", file: "stack", key: "fence.max_horizontal_m", type: "REAL32", unit: "m", min: 0.5, max: 1000.0, description: "offboard position targets at most this far from home horizontally", locked_in_flight: true}
  - {name: "GF_MAX_VER_DIST", file: "stack", key: "fence.max_height_m", type: "REAL32", unit: "m", min: 0.5, max: 1000.0, description: "take-off heights and offboard position targets at most this high above home", locked_in_flight: true}
  - {name: "SYS_FAILURE_EN", file: "stack", key: "safety.fault_injection", type: "INT32", unit: "", min: 0, max: 1, description: "MAV_CMD_INJECT_FAILURE obeyed (1) or refused (0); scheduled scenario faults always happen"}
