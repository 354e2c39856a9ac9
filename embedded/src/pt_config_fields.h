/* pt_config_fields.h -- written by embedded/tools/gen_config_fields.py from pneutune.embedded.config_fields
   (the one table of the self-tuner's settings across the C boundary). Do not edit: change the table and
   run the tool; tests/embedded fails while this file is stale.
   x[] and flags[] of pt_ffi_str_init, in order: F(ID, member, type, name) per entry, member of
   pt_str_config, type its C type (x: pt_real, or uint32_t for fine positioning's whole numbers), name the
   binding's and the vectors' column. */
#ifndef PT_CONFIG_FIELDS_H
#define PT_CONFIG_FIELDS_H

#define PT_CONFIG_X_FIELDS(F) \
    F(U_MIN_KPA, u_min_kpa, pt_real, "u_min_kpa") \
    F(U_MAX_KPA, u_max_kpa, pt_real, "u_max_kpa") \
    F(A1_0, a1_0, pt_real, "a1_0") \
    F(B2_0, b2_0, pt_real, "b2_0") \
    F(BALANCE0_KPA, balance0_kpa, pt_real, "balance0_kpa") \
    F(FORGETTING, forgetting, pt_real, "forgetting") \
    F(MAX_TRACE, max_trace, pt_real, "max_trace") \
    F(DEAD_ZONE_MM, dead_zone_mm, pt_real, "dead_zone_mm") \
    F(A1_LO, a1_lo, pt_real, "a1_lo") \
    F(A1_HI, a1_hi, pt_real, "a1_hi") \
    F(B2_LO, b2_lo, pt_real, "b2_lo") \
    F(B2_HI, b2_hi, pt_real, "b2_hi") \
    F(BALANCE_LO_KPA, balance_lo_kpa, pt_real, "balance_lo_kpa") \
    F(BALANCE_HI_KPA, balance_hi_kpa, pt_real, "balance_hi_kpa") \
    F(MAX_CONDITION, max_condition, pt_real, "max_condition") \
    F(CONTROLLER_RADIUS, controller_radius, pt_real, "controller_radius") \
    F(ROBUST_BAND_LO, robust_band_lo, pt_real, "robust_band_lo") \
    F(ROBUST_BAND_HI, robust_band_hi, pt_real, "robust_band_hi") \
    F(STUCK_GATE_MM, stuck_gate_mm, pt_real, "stuck_gate_mm") \
    F(CAUTIOUS_STEP_MM, cautious_step_mm, pt_real, "cautious_step_mm") \
    F(TRUST_TRAVEL_MM, trust_travel_mm, pt_real, "trust_travel_mm") \
    F(PREVIEW_AUTHORITY, preview_authority, pt_real, "preview_authority") \
    F(PREVIEW_MAX_ACCEL_MM, preview_max_accel_mm, pt_real, "preview_max_accel_mm") \
    F(COV00, covariance0[0][0], pt_real, "cov00") \
    F(COV01, covariance0[0][1], pt_real, "cov01") \
    F(COV02, covariance0[0][2], pt_real, "cov02") \
    F(COV10, covariance0[1][0], pt_real, "cov10") \
    F(COV11, covariance0[1][1], pt_real, "cov11") \
    F(COV12, covariance0[1][2], pt_real, "cov12") \
    F(COV20, covariance0[2][0], pt_real, "cov20") \
    F(COV21, covariance0[2][1], pt_real, "cov21") \
    F(COV22, covariance0[2][2], pt_real, "cov22") \
    F(FRICTION_C_UP0_KPA, friction.c_up0, pt_real, "friction_c_up0_kpa") \
    F(FRICTION_C_DOWN0_KPA, friction.c_down0, pt_real, "friction_c_down0_kpa") \
    F(FRICTION_RATE, friction.rate, pt_real, "friction_rate") \
    F(FRICTION_BAND_MM, friction.band, pt_real, "friction_band_mm") \
    F(FRICTION_GATE_MM, friction.gate, pt_real, "friction_gate_mm") \
    F(FRICTION_MAX_KPA, friction.c_max, pt_real, "friction_max_kpa") \
    F(FRICTION_SLEW_KPA, friction.slew, pt_real, "friction_slew_kpa") \
    F(FRICTION_RAMP_KPA, friction.ramp, pt_real, "friction_ramp_kpa") \
    F(FRICTION_LEAD, friction.lead, pt_real, "friction_lead") \
    F(FRICTION_TRACK_GAIN, friction.track_gain, pt_real, "friction_track_gain") \
    F(FINE_BAND_MM, fine.band_mm, pt_real, "fine_band_mm") \
    F(FINE_RANGE_MM, fine.range_mm, pt_real, "fine_range_mm") \
    F(FINE_EXIT_MM, fine.exit_mm, pt_real, "fine_exit_mm") \
    F(FINE_REST_SAMPLES, fine.rest_samples, uint32_t, "fine_rest_samples") \
    F(FINE_REST_PTP_MM, fine.rest_ptp_mm, pt_real, "fine_rest_ptp_mm") \
    F(FINE_DETECT_MM, fine.detect_mm, pt_real, "fine_detect_mm") \
    F(FINE_SLEW_KPA, fine.slew_kpa, pt_real, "fine_slew_kpa") \
    F(FINE_PULSE_SAMPLES, fine.pulse_samples, uint32_t, "fine_pulse_samples") \
    F(FINE_H0_KPA, fine.h0_kpa, pt_real, "fine_h0_kpa") \
    F(FINE_GROW, fine.grow, pt_real, "fine_grow") \
    F(FINE_STEP_KPA, fine.step_kpa, pt_real, "fine_step_kpa") \
    F(FINE_MAX_UP_KPA, fine.max_up_kpa, pt_real, "fine_max_up_kpa") \
    F(FINE_MAX_DOWN_KPA, fine.max_down_kpa, pt_real, "fine_max_down_kpa") \
    F(FINE_SLOPE_PER_KPA, fine.slope_per_kpa, pt_real, "fine_slope_per_kpa") \
    F(FINE_MAX_KPA, fine.max_kpa, pt_real, "fine_max_kpa") \
    F(FINE_AIM, fine.aim, pt_real, "fine_aim") \
    F(FINE_STUCK_DU_KPA, fine.stuck_du_kpa, pt_real, "fine_stuck_du_kpa") \
    F(FINE_STUCK_EVIDENCE, fine.stuck_evidence, uint32_t, "fine_stuck_evidence") \
    F(FINE_FREE_EVIDENCE, fine.free_evidence, uint32_t, "fine_free_evidence") \
    F(FINE_FREE_PASS_MM, fine.free_pass_mm, pt_real, "fine_free_pass_mm") \
    F(FINE_SETTLE_MAX_SAMPLES, fine.settle_max_samples, uint32_t, "fine_settle_max_samples") \
    F(FINE_KICK, fine.kick, pt_real, "fine_kick") \
    F(FINE_MAX_MOVE_MM, fine.max_move_mm, pt_real, "fine_max_move_mm") \
    F(FINE_FAR_AIM, fine.far_aim, pt_real, "fine_far_aim") \
    F(FINE_MEMORY, fine.memory, uint32_t, "fine_memory") \
    F(FINE_RANGE_STEP, fine.range_step, pt_real, "fine_range_step") \
    F(FINE_ENTRY_FLOOR, fine.entry_floor, pt_real, "fine_entry_floor") \
    F(FINE_STOP_MM, fine.stop_mm, pt_real, "fine_stop_mm") \
    F(FINE_RAMP_SAMPLES, fine.ramp_samples, uint32_t, "fine_ramp_samples") \
    F(OBSERVER_FRACTION, observer.fraction, pt_real, "observer_fraction") \
    F(OBSERVER_SAMPLE_TIME_S, observer.ts_s, pt_real, "observer_sample_time_s") \
    F(FINE_TRACK_SPEED_MM, pulse.speed_mm, pt_real, "fine_track_speed_mm") \
    F(FINE_TRACK_WINDOW, pulse.window, uint32_t, "fine_track_window") \
    F(FINE_TRACK_LEAD_SAMPLES, pulse.lead_samples, uint32_t, "fine_track_lead_samples") \
    F(FINE_TRACK_ENTER_MM, pulse.enter_mm, pt_real, "fine_track_enter_mm") \
    F(FINE_TRACK_TOL_MM, pulse.tol_mm, pt_real, "fine_track_tol_mm") \
    F(FINE_TRACK_REST_PTP_MM, pulse.rest_ptp_mm, pt_real, "fine_track_rest_ptp_mm") \
    F(FINE_TRACK_AIM, pulse.aim, pt_real, "fine_track_aim") \
    F(FINE_TRACK_MAX_MOVE_MM, pulse.max_move_mm, pt_real, "fine_track_max_move_mm") \
    F(FINE_TRACK_EXIT_MM, pulse.exit_mm, pt_real, "fine_track_exit_mm") \
    F(FINE_TRACK_MAX_UP_KPA, pulse.max_up_kpa, pt_real, "fine_track_max_up_kpa") \
    F(FRICTION_REVERSAL_MM, friction.reversal, pt_real, "friction_reversal_mm") \
    F(FINE_FAR_UP_KPA, fine.far_up_kpa, pt_real, "fine_far_up_kpa") \
    F(FINE_FAR_UP_MM, fine.far_up_mm, pt_real, "fine_far_up_mm") \
    F(FINE_FIRST_MOVE_MM, fine.first_move_mm, pt_real, "fine_first_move_mm") \
    F(FINE_CLIMB, fine.climb, pt_real, "fine_climb") \
    F(FINE_RISE_SAMPLES, fine.rise_samples, uint32_t, "fine_rise_samples") \
    F(FINE_BRACKET_MM, fine.bracket_mm, pt_real, "fine_bracket_mm") \
    F(FINE_FAR_WIDE_SAMPLES, fine.far_wide_samples, uint32_t, "fine_far_wide_samples") \
    F(FINE_FAR_WIDE_MM, fine.far_wide_mm, pt_real, "fine_far_wide_mm") \
    F(FINE_JUMP_BALANCE, fine.jump_balance, pt_real, "fine_jump_balance") \
    F(START_HOLD_KPA, start_hold_kpa, pt_real, "start_hold_kpa") \
    F(FINE_QUIET_MM, fine.quiet_mm, pt_real, "fine_quiet_mm") \
    F(FINE_QUIET_SIGMAS, fine.quiet_sigmas, pt_real, "fine_quiet_sigmas") \
    F(FINE_WAIT_TARGET, fine.wait_target, uint32_t, "fine_wait_target") \
    F(FINE_HOLD_START, fine.hold_start, uint32_t, "fine_hold_start") \
    F(FINE_ENTRY_JUMP_KPA, fine.entry_jump_kpa, pt_real, "fine_entry_jump_kpa") \
    F(FINE_DRIFT_SIGMAS, fine.drift_sigmas, pt_real, "fine_drift_sigmas") \
    F(FINE_LEVEL_STEP_KPA, fine.level_step_kpa, pt_real, "fine_level_step_kpa") \
    F(JUMP_SPREAD_SAMPLES, jump_spread_samples, uint32_t, "jump_spread_samples") \
    F(JUMP_SPREAD_MAX_MM, jump_spread_max_mm, pt_real, "jump_spread_max_mm") \
    F(CAUTIOUS_SEAL_STEP_MM, cautious_seal_step_mm, pt_real, "cautious_seal_step_mm")

#define PT_CONFIG_FLAG_FIELDS(F) \
    F(DIRECTIONAL, directional, int, "directional") \
    F(PROJECT, project, int, "project") \
    F(NYQUIST_ZERO, nyquist_zero, int, "nyquist_zero") \
    F(ANTI_WINDUP, anti_windup, int, "anti_windup") \
    F(DELAY_SAMPLES, delay_samples, uint32_t, "delay_samples") \
    F(INTEGRAL, integral, int, "integral") \
    F(SETPOINT_FILTER, setpoint_filter, int, "setpoint_filter") \
    F(PREVIEW, preview, int, "preview") \
    F(FRICTION, friction.on, int, "friction") \
    F(FINE_POSITIONING, fine.on, int, "fine_positioning") \
    F(HANDBACK_ENDS_CAUTION, handback_ends_caution, int, "handback_ends_caution") \
    F(FRICTION_OBSERVER, observer.on, int, "friction_observer") \
    F(TRACK_SLOW, pulse.on, int, "track_slow") \
    F(CAUTIOUS_SEAL_HOLD, cautious_seal_hold, int, "cautious_seal_hold")

enum { X_U_MIN_KPA, X_U_MAX_KPA, X_A1_0, X_B2_0, X_BALANCE0_KPA, X_FORGETTING, X_MAX_TRACE, X_DEAD_ZONE_MM, X_A1_LO,
    X_A1_HI, X_B2_LO, X_B2_HI, X_BALANCE_LO_KPA, X_BALANCE_HI_KPA, X_MAX_CONDITION, X_CONTROLLER_RADIUS,
    X_ROBUST_BAND_LO, X_ROBUST_BAND_HI, X_STUCK_GATE_MM, X_CAUTIOUS_STEP_MM, X_TRUST_TRAVEL_MM, X_PREVIEW_AUTHORITY,
    X_PREVIEW_MAX_ACCEL_MM, X_COV00, X_COV01, X_COV02, X_COV10, X_COV11, X_COV12, X_COV20, X_COV21, X_COV22,
    X_FRICTION_C_UP0_KPA, X_FRICTION_C_DOWN0_KPA, X_FRICTION_RATE, X_FRICTION_BAND_MM, X_FRICTION_GATE_MM,
    X_FRICTION_MAX_KPA, X_FRICTION_SLEW_KPA, X_FRICTION_RAMP_KPA, X_FRICTION_LEAD, X_FRICTION_TRACK_GAIN,
    X_FINE_BAND_MM, X_FINE_RANGE_MM, X_FINE_EXIT_MM, X_FINE_REST_SAMPLES, X_FINE_REST_PTP_MM, X_FINE_DETECT_MM,
    X_FINE_SLEW_KPA, X_FINE_PULSE_SAMPLES, X_FINE_H0_KPA, X_FINE_GROW, X_FINE_STEP_KPA, X_FINE_MAX_UP_KPA,
    X_FINE_MAX_DOWN_KPA, X_FINE_SLOPE_PER_KPA, X_FINE_MAX_KPA, X_FINE_AIM, X_FINE_STUCK_DU_KPA, X_FINE_STUCK_EVIDENCE,
    X_FINE_FREE_EVIDENCE, X_FINE_FREE_PASS_MM, X_FINE_SETTLE_MAX_SAMPLES, X_FINE_KICK, X_FINE_MAX_MOVE_MM,
    X_FINE_FAR_AIM, X_FINE_MEMORY, X_FINE_RANGE_STEP, X_FINE_ENTRY_FLOOR, X_FINE_STOP_MM, X_FINE_RAMP_SAMPLES,
    X_OBSERVER_FRACTION, X_OBSERVER_SAMPLE_TIME_S, X_FINE_TRACK_SPEED_MM, X_FINE_TRACK_WINDOW,
    X_FINE_TRACK_LEAD_SAMPLES, X_FINE_TRACK_ENTER_MM, X_FINE_TRACK_TOL_MM, X_FINE_TRACK_REST_PTP_MM, X_FINE_TRACK_AIM,
    X_FINE_TRACK_MAX_MOVE_MM, X_FINE_TRACK_EXIT_MM, X_FINE_TRACK_MAX_UP_KPA, X_FRICTION_REVERSAL_MM, X_FINE_FAR_UP_KPA,
    X_FINE_FAR_UP_MM, X_FINE_FIRST_MOVE_MM, X_FINE_CLIMB, X_FINE_RISE_SAMPLES, X_FINE_BRACKET_MM,
    X_FINE_FAR_WIDE_SAMPLES, X_FINE_FAR_WIDE_MM, X_FINE_JUMP_BALANCE, X_START_HOLD_KPA, X_FINE_QUIET_MM,
    X_FINE_QUIET_SIGMAS, X_FINE_WAIT_TARGET, X_FINE_HOLD_START, X_FINE_ENTRY_JUMP_KPA, X_FINE_DRIFT_SIGMAS,
    X_FINE_LEVEL_STEP_KPA, X_JUMP_SPREAD_SAMPLES, X_JUMP_SPREAD_MAX_MM, X_CAUTIOUS_SEAL_STEP_MM, X_N };
enum { FL_DIRECTIONAL, FL_PROJECT, FL_NYQUIST_ZERO, FL_ANTI_WINDUP, FL_DELAY_SAMPLES, FL_INTEGRAL, FL_SETPOINT_FILTER,
    FL_PREVIEW, FL_FRICTION, FL_FINE_POSITIONING, FL_HANDBACK_ENDS_CAUTION, FL_FRICTION_OBSERVER, FL_TRACK_SLOW,
    FL_CAUTIOUS_SEAL_HOLD, FL_N };

#endif /* PT_CONFIG_FIELDS_H */
