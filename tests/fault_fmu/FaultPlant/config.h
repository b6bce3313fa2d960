/* FaultPlant: a fault-injection plant for the tests (tests/fault_fmu/README.md).
 *
 * The one place where value references are defined; FMI2.xml uses the same
 * numbers and names (models/build.py refuses to build otherwise). The
 * variables are listed in value-reference order, so the FMI 2.0 index of a
 * variable is its value reference + 1.
 */
#ifndef FAULTPLANT_CONFIG_H
#define FAULTPLANT_CONFIG_H

#define MODEL_IDENTIFIER    FaultPlant
#define MODEL_NAME          "FaultPlant"
#define INSTANTIATION_TOKEN "{7c1f4a52-93de-4b08-a6e1-5f2d8c0b7e34}"

typedef enum {
    vr_time      = 0,   /* s, independent variable */

    /* inputs, held constant over a communication step */
    vr_v_ref     = 1,   /* m/s */
    vr_omega_ref = 2,   /* rad/s */

    /* outputs */
    vr_x         = 3,   /* m */
    vr_y         = 4,   /* m */
    vr_theta     = 5,   /* rad, unwrapped */
    vr_v         = 6,   /* m/s */
    vr_omega     = 7,   /* rad/s */

    /* parameters (causality=parameter, variability=fixed) */
    vr_x0        = 8,   /* m */
    vr_y0        = 9,   /* m */
    vr_theta0    = 10,  /* rad */
    vr_T_v       = 11,  /* s, lag of the forward speed */
    vr_T_w       = 12,  /* s, lag of the yaw rate */
    vr_h_int     = 13,  /* s, RK4 sub-step */
    vr_m         = 14,  /* kg, unused by the dynamics; must be > 0 (like the Unicycle's) */
    vr_nan_at    = 15,  /* s, outputs NaN from then on; < 0: never */
    vr_error_at  = 16,  /* s, doStep returns fmi2Error from then on; < 0: never */
    vr_segfault_at = 17, /* s, doStep dereferences NULL then; < 0: never */
    vr_abort_at  = 18,  /* s, doStep calls abort() then; < 0: never */
    vr_hang_at   = 19,  /* s, doStep sleeps forever then; < 0: never */
    vr_refuse    = 20,  /* 1: setting it is refused (as an out-of-range parameter is); 0: accepted */
    vr_arm_x0_above = 21, /* m, the faults above are armed only when x0 > arm_x0_above */

    N_VARIABLES  = 22
} ValueReference;

/* Components of the continuous state integrated by RK4. */
typedef enum {
    S_X = 0,   /* m */
    S_Y,       /* m */
    S_THETA,   /* rad */
    S_V,       /* m/s */
    S_OMEGA,   /* rad/s */
    N_STATES
} StateIndex;

typedef struct {
    double x0, y0, theta0, T_v, T_w, h_int, m;
    double nan_at, error_at, segfault_at, abort_at, hang_at, refuse, arm_x0_above;

    /* inputs (zero-order hold over each doStep) */
    double v_ref, omega_ref;

    double s[N_STATES];
    /* s: the model's own clock, the end of the last doStep (a sum of the step
     * sizes; the faults compare it with a tolerance of 1e-9 s) */
    double t;
    double inv_T_v, inv_T_w;  /* 1/s */
} ModelData;

#endif /* FAULTPLANT_CONFIG_H */
