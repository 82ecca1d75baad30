# smc-sitl: the built-in PX4-like flight controller (sitl/smc_sitl/config.py holds the schema;
# fields with a PX4-style name are also its MAVLink parameter table, PARAM_* protocol).
# Units are SI unless a PX4 parameter of the same name uses another (deg, deg/s), as noted.
# The inner-loop gains (MC_* attitude / rate, MPC_* position; sections attitude: and
# position: of the parameter table) are in params/gains/px4_cascade.yaml, shared with the
# in-process controller px4_cascade.
rates:
  plant_rate_hz: 1000            # SIM_RATE: RK4 step of the plant (paper: 1 ms)
  inner_loop_decimation: 2       # SIM_CTRL_DEC: inner loops run every N plant steps (500 Hz)
  rt_spin_us: 1000.0             # SIM_RT_SPIN: real time, armed or in the air: poll (busy-wait)
                                 #   this long before each deadline; >= one period never sleeps
                                 #   (precise, one busy core: a wake-up from sleep takes this VM up
                                 #   to ~1 ms). Disarmed on the ground it sleeps instead and runs
                                 #   the due steps in bursts every SIM_IDLE_PACE (sitl/README.md)
  idle_pace_s: 0.01              # SIM_IDLE_PACE: real time, disarmed on the ground: no busy wait;
                                 #   sleep and run the due steps in bursts this far apart (streams
                                 #   keep their simulated-time stamps; input is served at once)
  lockstep_steps: 1              # SIM_LS_STEPS: plant steps per accepted setpoint in lockstep
  lockstep_spin_us: 2000.0       # SIM_LS_SPIN: lockstep, poll this long for the next setpoint
                                 #   before sleeping: a wake-up from sleep costs this VM ~0.1-0.5 ms
                                 #   per step, more than the step itself
  lockstep_stall_s: 5.0          # SIM_LS_STALL_T: lockstep, armed: the client that stepped the
                                 #   clock counts as gone after this long (wall s) without any
                                 #   message from it (smc-offboard and MAVSDK send a HEARTBEAT
                                 #   every second), or at once when its socket is closed (ICMP
                                 #   port unreachable); then the SITL runs in real time so that
                                 #   the COM_OF_LOSS_T failsafe acts. A slow client that still
                                 #   talks keeps it in lockstep
offboard:
  loss_timeout_s: 1.0            # COM_OF_LOSS_T
  loss_action: 0                 # COM_OBL_ACT (PX4 <= 1.13): 0 land, 1 hold, 2 return; 1.14+
                                 #   has COM_OBL_RC_ACT instead (sitl/smc_sitl/personalities)
                                 # OFFBOARD is available while the last setpoint is younger than
                                 #   COM_OF_LOSS_T (PX4 offboardCheck): no minimum stream
commander:
  disarm_land_s: 2.0             # COM_DISARM_LAND: auto-disarm after landing
  disarm_preflight_s: 10.0       # COM_DISARM_PRFLT: auto-disarm if armed and not flown; 0 off
  takeoff_alt_m: 2.5             # MIS_TAKEOFF_ALT
  takeoff_speed_m_s: 1.5         # MPC_TKO_SPEED
  land_speed_m_s: 0.7            # MPC_LAND_SPEED
  arm_max_tilt_deg: 60.0         # COM_ARM_IMU_ANG-like: no arming when tilted more
home:
  lat_deg: 47.397742             # SIM_HOME_LAT (PX4 SITL default, Zurich)
  lon_deg: 8.545594              # SIM_HOME_LON
  alt_m: 488.0                   # SIM_HOME_ALT (AMSL)
  spawn_yaw_ned_rad: 0.0         # SIM_SPAWN_YAW: facing north, as PX4 SITL
battery:
  voltage_v: 12.15               # SIM_BAT_V: reported battery voltage (3S)
  capacity_mah: 5000.0           # SIM_BAT_CAP
  drain_a_per_n: 0.4             # SIM_BAT_DRAIN: current = k * total rotor thrust
link:
  system_id: 1                   # MAV_SYS_ID
  component_id: 1                # MAV_COMP_ID
  gcs_port: 18570                # PX4 SITL GCS link: binds here ...
  gcs_remote_port: 14550         # ... and speaks first to 127.0.0.1 on this one
  api_port: 14580                # offboard / API link
  api_remote_port: 14540
  idle_heartbeat_s: 1.0          # lockstep: heartbeat period (wall s) while no setpoint arrives
streams:                         # default rates (Hz) per link, PX4 "normal" / "onboard" modes;
                                 # parameters SR_GCS_<MSG> / SR_API_<MSG> (ATT, ATT_Q, LPOS, ...)
  gcs:
    attitude: 50.0
    attitude_quaternion: 50.0
    local_position_ned: 50.0
    attitude_target: 50.0
    servo_output_raw: 50.0
    sys_status: 1.0
    extended_sys_state: 1.0
    battery_status: 0.5
    highres_imu: 0.0
    odometry: 0.0
    global_position_int: 50.0    # px4-rc.mavlink: 50 Hz on the GCS link of PX4 SITL
    home_position: 0.5
    system_time: 1.0
    gps_raw_int: 5.0             # PX4 "normal" mode
    vfr_hud: 4.0
    estimator_status: 0.5
    altitude: 1.0
    position_target_local_ned: 50.0  # px4-rc.mavlink
  api:
    attitude: 100.0
    attitude_quaternion: 50.0
    local_position_ned: 30.0
    attitude_target: 10.0
    servo_output_raw: 10.0
    sys_status: 5.0
    extended_sys_state: 5.0
    battery_status: 0.5
    highres_imu: 50.0
    odometry: 30.0
    global_position_int: 50.0
    home_position: 0.5
    system_time: 1.0
    gps_raw_int: 10.0            # "onboard": every GPS fix (PX4 SITL's GPS gives 10 Hz)
    vfr_hud: 10.0
    estimator_status: 1.0
    altitude: 10.0
    position_target_local_ned: 10.0
autopilot:
  px4_version: 113               # SIM_PX4_VER: the PX4 release played, 113 / 114 / 115 (1.13 ...
                                 #   1.15; --px4-version): identity and accepted setpoints; 1.13
                                 #   is the one that takes SET_ACTUATOR_CONTROL_TARGET
  name: px4                      # the autopilot played: px4, or ardupilot (--autopilot; ArduCopter's
                                 #   parameters in params/ardupilot.yaml, TCP server 5760 first)
