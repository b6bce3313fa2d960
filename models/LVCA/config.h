/* LVCA filter FMU: identifiers, value references and the model data.
 *
 * This file is the one place where value references are defined. The number
 * of robots N_ROBOTS is fixed at build time: models/build.py rewrites the
 * N_ROBOTS and INSTANTIATION_TOKEN lines for `--lvca-robots N` (the token
 * ends in N, so FMUs for different N never share one) and generates FMI2.xml
 * and FMI3.xml from this file; the committed descriptions are those for
 * N_ROBOTS = 4 and must equal the generated ones (checked by the build and
 * the tests).
 *
 * Layout: a few global variables (vr_*), then one block of ROBOT_STRIDE
 * value references per robot, robot i (1-based, named "robot<i>.<field>")
 * starting at ROBOT_BASE + ROBOT_STRIDE*(i - 1), with the field offsets ro_*.
 */
#ifndef LVCA_CONFIG_H
#define LVCA_CONFIG_H

#define MODEL_IDENTIFIER    LVCA
#define MODEL_NAME          "LVCA"
#define N_ROBOTS            4
#define INSTANTIATION_TOKEN "{6d0e3c2a-8f4b-4e51-a7c9-000000000004}"

#define ROBOT_BASE   5
#define ROBOT_STRIDE 14

/* Offsets inside a robot's block. */
typedef enum {
    /* inputs: the robot's measured state and its operator's command */
    ro_x      = 0,   /* m */
    ro_y      = 1,   /* m */
    ro_theta  = 2,   /* rad */
    ro_v      = 3,   /* m/s, signed forward speed */
    ro_v_ref  = 4,   /* m/s, the operator's linear reference */

    /* parameters (causality=parameter, variability=fixed) */
    ro_radius = 5,   /* m, safety radius, > 0 */
    ro_v_max  = 6,   /* m/s, largest admissible |v|, >= 0 */

    /* outputs, direct feedthrough of the inputs */
    ro_v_new  = 7,   /* m/s, the filtered linear reference */
    ro_force  = 8,   /* N, the haptic force -k_v (v_ref - v_new) */

    /* parameters of the safe variant (variant = 1; lvca.Braking's fields) */
    ro_footprint_radius = 9,    /* m, the robot's real radius, > 0 */
    ro_brake_lag        = 10,   /* s, >= 0: B(v) = lag |v| + v^2 / (2 decel) */
    ro_brake_decel      = 11,   /* m/s^2, > 0, +inf (or DBL_MAX) for no limit */
    ro_brake_delay      = 12,   /* s, >= 0, the loop's delay */
    ro_brake_creep      = 13    /* m/s, >= 0, the creep while commanded 0 and turning */
} RobotField;

typedef enum {
    vr_time     = 0,   /* s, independent variable */

    /* parameters (causality=parameter, variability=fixed) */
    vr_tau      = 1,   /* s, time horizon, > 0, +inf allowed */
    vr_k_v      = 2,   /* N.s/m, haptic gain */
    vr_variant  = 3,   /* 0: the paper's filter, 1: the safe variant (lvca_safe.h) */
    vr_h        = 4,   /* s, the communication step the safe variant's bound assumes, > 0 */

    N_VARIABLES = ROBOT_BASE + ROBOT_STRIDE * N_ROBOTS
} ValueReference;

typedef struct {
    /* parameters */
    double tau, k_v, variant, h;
    double radius[N_ROBOTS], v_max[N_ROBOTS];
    double footprint_radius[N_ROBOTS], brake_lag[N_ROBOTS], brake_decel[N_ROBOTS];
    double brake_delay[N_ROBOTS], brake_creep[N_ROBOTS];

    /* inputs */
    double x[N_ROBOTS], y[N_ROBOTS], theta[N_ROBOTS], v[N_ROBOTS], v_ref[N_ROBOTS];

    /* the safe variant's state (lvca.HoldState): where each held robot
     * settled, (x, y) per robot, and whether it is anchored; it advances at
     * each doStep (to next_anchor, next_anchored) */
    double anchor[2 * N_ROBOTS];
    unsigned char anchored[N_ROBOTS];

    /* outputs: a cache of the kernel's result for the current inputs,
     * parameters and state, valid while outputs_valid is nonzero (every set
     * and every doStep clears it); v_paper is the paper filter's v_new, and
     * next_* the state after this step (safe variant) */
    double v_new[N_ROBOTS], force[N_ROBOTS], v_paper[N_ROBOTS];
    double next_anchor[2 * N_ROBOTS];
    unsigned char next_anchored[N_ROBOTS];
    int outputs_valid;
} ModelData;

#endif /* LVCA_CONFIG_H */
