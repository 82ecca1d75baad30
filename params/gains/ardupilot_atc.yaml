# ardupilot_atc: ArduCopter's attitude controller as the SITL's ArduPilot personality runs it
# (src/smc_offboard/autopilots/ardupilot_atc.py). Keys are ArduPilot parameter names (lower case, ArduPilot
# units); the personality exposes each as the MAVLink parameter named on its line.
# Sources: "log" = PARM Value (= its Default) in ../shared/data/logs/arducopter-sitl-smc-offboard-
# rates-s1.bin (ArduCopter V4.7.0-dev, master of 2025-05-02, SITL quad); "hdr" = the default in
# libraries/AC_AttitudeControl/AC_AttitudeControl.h of ArduPilot master.
rat_rll:                  # ATC_RAT_RLL_*  (AC_PID, output = normalised roll command)
  p: 0.135                #   ATC_RAT_RLL_P     log
  i: 0.135                #   ATC_RAT_RLL_I     log
  d: 0.0036               #   ATC_RAT_RLL_D     log
  ff: 0.0                 #   ATC_RAT_RLL_FF    log
  imax: 0.5               #   ATC_RAT_RLL_IMAX  log
  fltt_hz: 20.0           #   ATC_RAT_RLL_FLTT  log
  flte_hz: 0.0            #   ATC_RAT_RLL_FLTE  log
  fltd_hz: 20.0           #   ATC_RAT_RLL_FLTD  log
rat_pit:                  # ATC_RAT_PIT_*
  p: 0.135                #   log
  i: 0.135                #   log
  d: 0.0036               #   log
  ff: 0.0                 #   log
  imax: 0.5               #   log
  fltt_hz: 20.0           #   log
  flte_hz: 0.0            #   log
  fltd_hz: 20.0           #   log
rat_yaw:                  # ATC_RAT_YAW_*
  p: 0.3                  #   log
  i: 0.02                 #   log
  d: 0.0                  #   log
  ff: 0.0                 #   log
  imax: 0.5               #   log
  fltt_hz: 20.0           #   log
  flte_hz: 2.5            #   log
  fltd_hz: 20.0           #   log
ang_rll_p: 4.5            # ATC_ANG_RLL_P    log; hdr AC_ATTITUDE_CONTROL_ANGLE_P 4.5
ang_pit_p: 4.5            # ATC_ANG_PIT_P    log; hdr
ang_yaw_p: 4.5            # ATC_ANG_YAW_P    log; hdr
accel_r_max_cdss: 110000.0  # ATC_ACCEL_R_MAX (cdeg/s^2) log; hdr ..._ACCEL_RP_MAX_DEFAULT_CDSS
accel_p_max_cdss: 110000.0  # ATC_ACCEL_P_MAX  log; hdr
accel_y_max_cdss: 27000.0   # ATC_ACCEL_Y_MAX  log; hdr ..._ACCEL_Y_MAX_DEFAULT_CDSS
rate_r_max_degs: 0.0      # ATC_RATE_R_MAX (deg/s, 0 = no limit) log
rate_p_max_degs: 0.0      # ATC_RATE_P_MAX   log
rate_y_max_degs: 0.0      # ATC_RATE_Y_MAX   log
input_tc_s: 0.15          # ATC_INPUT_TC (s) log
rate_ff_enab: 1           # ATC_RATE_FF_ENAB log; hdr AC_ATTITUDE_CONTROL_RATE_BF_FF_DEFAULT
angle_boost: 1            # ATC_ANGLE_BOOST  log (AC_AttitudeControl.cpp var_info default 1)
thr_mix_max: 0.5          # ATC_THR_MIX_MAX  log; hdr AC_ATTITUDE_CONTROL_MAX_DEFAULT. In flight in
                          #   GUIDED, Copter::update_throttle_mix sets the mix to this (MOTB.ThrAvMx
                          #   = 0.5 x 0.39 = 0.195 at zero throttle in the log)
acro_rp_rate_tc_s: 0.0    # ACRO_RP_RATE_TC  log: Copter::set_mode hands it to the attitude
                          #   controller as the roll/pitch rate-input time constant in every mode
pilot_y_rate_tc_s: 0.0    # PILOT_Y_RATE_TC  log: the yaw rate-input time constant
mot_thst_expo: 0.65       # MOT_THST_EXPO    log
mot_thst_hover: 0.39      # MOT_THST_HOVER   log (MOT_HOVER_LEARN 2; stayed 0.39 all flight, CTUN.ThH)
mot_spin_min: 0.15        # MOT_SPIN_MIN     log
mot_spin_max: 0.95        # MOT_SPIN_MAX     log
mot_yaw_headroom: 200.0   # MOT_YAW_HEADROOM log
ins_gyro_filter_hz: 20.0  # INS_GYRO_FILTER  log (2-pole low-pass on the gyro the rate loop uses)
frame_prop_expo: 0.65     # not an autopilot parameter: the SITL frame's own thrust curve,
                          #   libraries/SITL/SIM_Frame.h Model.propExpo (thrust ~ (1-e)c + e c^2)
