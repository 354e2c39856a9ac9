/* pt_config_fields.h -- written by embedded/tools/gen_config_fields.py from pneutune.embedded.config_fields
   (the one table of the self-tuner's settings across the C boundary). Do not edit: change the table and
   run the tool; tests/embedded fails while this file is stale.
   x[] and flags[] of pt_ffi_str_init, in order: F(ID, member, [type,] name) per entry, member of
   pt_str_config, name the binding's and the vectors' column. */
#ifndef PT_CONFIG_FIELDS_H
#define PT_CONFIG_FIELDS_H

#define PT_CONFIG_X_FIELDS(F) \
    F(U_MIN_KPA, u_min_kpa, "u_min_kpa") \
    F(U_MAX_KPA, u_max_kpa, "u_max_kpa") \
    F(A1_0, a1_0, "a1_0") \
    F(B2_0, b2_0, "b2_0") \
    F(BALANCE0_KPA, balance0_kpa, "balance0_kpa") \
    F(FORGETTING, forgetting, "forgetting") \
    F(MAX_TRACE, max_trace, "max_trace") \
    F(DEAD_ZONE_MM, dead_zone_mm, "dead_zone_mm") \
    F(A1_LO, a1_lo, "a1_lo") \
    F(A1_HI, a1_hi, "a1_hi") \
    F(B2_LO, b2_lo, "b2_lo") \
    F(B2_HI, b2_hi, "b2_hi") \
    F(BALANCE_LO_KPA, balance_lo_kpa, "balance_lo_kpa") \
    F(BALANCE_HI_KPA, balance_hi_kpa, "balance_hi_kpa") \
    F(MAX_CONDITION, max_condition, "max_condition") \
    F(CONTROLLER_RADIUS, controller_radius, "controller_radius") \
    F(ROBUST_BAND_LO, robust_band_lo, "robust_band_lo") \
    F(ROBUST_BAND_HI, robust_band_hi, "robust_band_hi") \
    F(STUCK_GATE_MM, stuck_gate_mm, "stuck_gate_mm") \
    F(CAUTIOUS_STEP_MM, cautious_step_mm, "cautious_step_mm") \
    F(TRUST_TRAVEL_MM, trust_travel_mm, "trust_travel_mm") \
    F(PREVIEW_AUTHORITY, preview_authority, "preview_authority") \
    F(PREVIEW_MAX_ACCEL_MM, preview_max_accel_mm, "preview_max_accel_mm") \
    F(COV00, covariance0[0][0], "cov00") \
    F(COV01, covariance0[0][1], "cov01") \
    F(COV02, covariance0[0][2], "cov02") \
    F(COV10, covariance0[1][0], "cov10") \
    F(COV11, covariance0[1][1], "cov11") \
    F(COV12, covariance0[1][2], "cov12") \
    F(COV20, covariance0[2][0], "cov20") \
    F(COV21, covariance0[2][1], "cov21") \
    F(COV22, covariance0[2][2], "cov22") \
    F(FRICTION_C_UP0_KPA, friction.c_up0, "friction_c_up0_kpa") \
    F(FRICTION_C_DOWN0_KPA, friction.c_down0, "friction_c_down0_kpa") \
    F(FRICTION_RATE, friction.rate, "friction_rate") \
    F(FRICTION_BAND_MM, friction.band, "friction_band_mm") \
    F(FRICTION_GATE_MM, friction.gate, "friction_gate_mm") \
    F(FRICTION_MAX_KPA, friction.c_max, "friction_max_kpa") \
    F(FRICTION_SLEW_KPA, friction.slew, "friction_slew_kpa") \
    F(FRICTION_RAMP_KPA, friction.ramp, "friction_ramp_kpa")

#define PT_CONFIG_FLAG_FIELDS(F) \
    F(DIRECTIONAL, directional, int, "directional") \
    F(PROJECT, project, int, "project") \
    F(NYQUIST_ZERO, nyquist_zero, int, "nyquist_zero") \
    F(ANTI_WINDUP, anti_windup, int, "anti_windup") \
    F(DELAY_SAMPLES, delay_samples, uint32_t, "delay_samples") \
    F(INTEGRAL, integral, int, "integral") \
    F(SETPOINT_FILTER, setpoint_filter, int, "setpoint_filter") \
    F(PREVIEW, preview, int, "preview") \
    F(FRICTION, friction.on, int, "friction")

enum { X_U_MIN_KPA, X_U_MAX_KPA, X_A1_0, X_B2_0, X_BALANCE0_KPA, X_FORGETTING, X_MAX_TRACE, X_DEAD_ZONE_MM, X_A1_LO,
    X_A1_HI, X_B2_LO, X_B2_HI, X_BALANCE_LO_KPA, X_BALANCE_HI_KPA, X_MAX_CONDITION, X_CONTROLLER_RADIUS,
    X_ROBUST_BAND_LO, X_ROBUST_BAND_HI, X_STUCK_GATE_MM, X_CAUTIOUS_STEP_MM, X_TRUST_TRAVEL_MM, X_PREVIEW_AUTHORITY,
    X_PREVIEW_MAX_ACCEL_MM, X_COV00, X_COV01, X_COV02, X_COV10, X_COV11, X_COV12, X_COV20, X_COV21, X_COV22,
    X_FRICTION_C_UP0_KPA, X_FRICTION_C_DOWN0_KPA, X_FRICTION_RATE, X_FRICTION_BAND_MM, X_FRICTION_GATE_MM,
    X_FRICTION_MAX_KPA, X_FRICTION_SLEW_KPA, X_FRICTION_RAMP_KPA, X_N };
enum { FL_DIRECTIONAL, FL_PROJECT, FL_NYQUIST_ZERO, FL_ANTI_WINDUP, FL_DELAY_SAMPLES, FL_INTEGRAL, FL_SETPOINT_FILTER,
    FL_PREVIEW, FL_FRICTION, FL_N };

#endif /* PT_CONFIG_FIELDS_H */
