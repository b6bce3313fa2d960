/* KinematicLag robot plant: identifiers, value references and the model data.
 *
 * This file is the one place where value references are defined. FMI2.xml and
 * FMI3.xml must use the same numbers and names; models/build.py refuses to build
 * an FMU whose description disagrees with this enum (and tests check it too).
 * The descriptions list the variables in value-reference order, so the FMI 2.0
 * ModelVariables index of a variable is its value reference + 1.
 *
 * The interface imitates a foreign FMU on purpose: other names than the
 * Unicycle's, speeds in km/h, angles in degrees, and no yaw-rate output.
 * Internally everything is SI (m, s, rad).
 */
#ifndef KINEMATICLAG_CONFIG_H
#define KINEMATICLAG_CONFIG_H

#define MODEL_IDENTIFIER    KinematicLag
#define MODEL_NAME          "KinematicLag"
#define INSTANTIATION_TOKEN "{5d0f3c1e-8a47-4b2e-9c61-2f7e0b9a4d13}"

typedef enum {
    vr_time          = 0,   /* s, independent variable */

    /* inputs, held constant over a communication step */
    vr_speed_cmd     = 1,   /* km/h */
    vr_yaw_rate_cmd  = 2,   /* deg/s */

    /* outputs */
    vr_pos_x         = 3,   /* m */
    vr_pos_y         = 4,   /* m */
    vr_heading       = 5,   /* deg, unwrapped */
    vr_speed         = 6,   /* km/h */
    vr_accel         = 7,   /* m/s2, dv/dt after the acceleration limit */

    /* parameters (causality=parameter, variability=fixed) */
    vr_start_x       = 8,   /* m */
    vr_start_y       = 9,   /* m */
    vr_start_heading = 10,  /* deg */
    vr_T_v           = 11,  /* s */
    vr_T_w           = 12,  /* s */
    vr_a_max         = 13,  /* m/s2 */
    vr_v_limit       = 14,  /* m/s */
    vr_h_int         = 15,  /* s */

    N_VARIABLES      = 16
} ValueReference;

/* Components of the continuous state integrated by RK4, all SI. */
typedef enum {
    S_X = 0,   /* m */
    S_Y,       /* m */
    S_THETA,   /* rad */
    S_V,       /* m/s */
    S_OMEGA,   /* rad/s */
    N_STATES
} StateIndex;

typedef struct {
    /* parameters, in the units of the interface (start_heading in deg) */
    double start_x, start_y, start_heading;
    double T_v, T_w, a_max, v_limit, h_int;

    /* inputs as the host set them (km/h, deg/s), zero-order hold over each doStep */
    double speed_cmd, yaw_rate_cmd;

    /* continuous state, SI */
    double s[N_STATES];

    /* constants derived from the parameters and inputs, refreshed whenever one is set */
    double v_target;     /* m/s: speed_cmd in m/s, saturated to +-v_limit */
    double omega_target; /* rad/s: yaw_rate_cmd in rad/s */
    double inv_T_v;      /* 1/s */
    double inv_T_w;      /* 1/s */
} ModelData;

#endif /* KINEMATICLAG_CONFIG_H */
