# smc-sitl --autopilot ardupilot: the ArduCopter parameters this SITL implements, with
# ArduCopter's names, units and defaults (ArduPilot master of 2025-05-02, "ArduCopter
# V4.7.0-dev": the PARM records of ../shared/data/logs/arducopter-sitl-smc-offboard-rates-s1.bin,
# which hold each parameter's value and default). Schema: sitl/smc_sitl/personalities/ardupilot.py
# (ArduCopterParams). The ATC_* / MOT_* attitude-controller parameters are in
# params/gains/ardupilot_atc.yaml. Units are ArduPilot's (cm, cm/s, cdeg, ms), as on the wire.
guided:
  options: 0                   # GUID_OPTIONS bitmask; 8 = SET_ATTITUDE_TARGET thrust is thrust
                               #   (0: thrust is a climb-rate stick, 0.5 = hold altitude)
  timeout_s: 3.0               # GUID_TIMEOUT: no angle / rate / velocity target this long ->
                               #   level, hold altitude (velocity -> zero)
wpnav:
  speed_cm_s: 1000.0           # WPNAV_SPEED: horizontal speed of RTL (RTL_SPEED 0)
  speed_up_cm_s: 250.0         # WPNAV_SPEED_UP: climb limit (GUIDED take-off, climb-rate stick)
  speed_dn_cm_s: 150.0         # WPNAV_SPEED_DN: descent limit (and LAND above LAND_ALT_LOW)
  radius_cm: 200.0             # WPNAV_RADIUS: waypoint radius
pilot:
  speed_up_cm_s: 250           # PILOT_SPEED_UP
  speed_dn_cm_s: 0             # PILOT_SPEED_DN (0: PILOT_SPEED_UP); ALT_HOLD / LOITER with the
                               #   simulated RC's throttle stick at its minimum descend at it
land:
  speed_cm_s: 50               # LAND_SPEED: final descent
  speed_high_cm_s: 0           # LAND_SPEED_HIGH (0: WPNAV_SPEED_DN) above LAND_ALT_LOW
  alt_low_cm: 1000             # LAND_ALT_LOW
rtl:
  alt_cm: 1500                 # RTL_ALT: return altitude above home (or stay higher)
  alt_final_cm: 0              # RTL_ALT_FINAL: 0 = land at home
  loit_time_ms: 5000           # RTL_LOIT_TIME: hover above home before the descent
  speed_cm_s: 0                # RTL_SPEED (0: WPNAV_SPEED)
arming:
  disarm_delay_s: 10           # DISARM_DELAY: auto-disarm this long after landing (or after
                               #   arming without taking off); 0 off
  spool_time_s: 0.5            # MOT_SPOOL_TIME: LAND / RTL disarm this long after touch-down
frame:
  angle_max_cdeg: 3000         # ANGLE_MAX: lean angle limit of the position modes
  frame_class: 1               # FRAME_CLASS: 1 quad
  frame_type: 0                # FRAME_TYPE: 0 plus (the plant's rotors: left, front, right, back)
  sysid: 1                     # MAV_SYSID (SYSID_THISMAV up to 4.6)
ekf:
  boot_s: 2.35                 # SIM_BOOT_S: "ArduPilot Ready" (HEARTBEAT system_status BOOT before)
  origin_s: 20.0               # SIM_EKF_ORIGIN_S: simulated time of "EKF3 IMU0 origin set"
                               #   (GPS_GLOBAL_ORIGIN, HOME_POSITION); 19.9 s in the shared log
  warmup_s: 41.5               # SIM_EKF_WARMUP_S: "EKF3 IMU0 is using GPS": position estimate,
                               #   LOCAL_POSITION_NED / GLOBAL_POSITION_INT, arming in the
                               #   position modes; 41.5 s in the shared log (tests set ~1 s)
streams:                       # MAVn_* (SRn_* up to 4.6): stream-group rates (Hz) per MAVLink
                               #   link: MAV1 = the TCP server (SERIAL0), MAV2, MAV3 = --out or --serial;
                               #   all 0 in ArduCopter (a GCS asks: REQUEST_DATA_STREAM,
                               #   SET_MESSAGE_INTERVAL)
  mav1: {raw_sens: 0, ext_stat: 0, rc_chan: 0, raw_ctrl: 0, position: 0, extra1: 0, extra2: 0,
         extra3: 0, params: 0, adsb: 0}
  mav2: {raw_sens: 0, ext_stat: 0, rc_chan: 0, raw_ctrl: 0, position: 0, extra1: 0, extra2: 0,
         extra3: 0, params: 0, adsb: 0}
  mav3: {raw_sens: 0, ext_stat: 0, rc_chan: 0, raw_ctrl: 0, position: 0, extra1: 0, extra2: 0,
         extra3: 0, params: 0, adsb: 0}
