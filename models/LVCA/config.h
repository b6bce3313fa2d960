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

#define ROBOT_BASE   3
#define ROBOT_STRIDE 9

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
    ro_force  = 8    /* N, the haptic force -k_v (v_ref - v_new) */
} RobotField;

typedef enum {
    vr_time     = 0,   /* s, independent variable */

    /* parameters (causality=parameter, variability=fixed) */
    vr_tau      = 1,   /* s, time horizon, > 0, +inf allowed */
    vr_k_v      = 2,   /* N.s/m, haptic gain */

    N_VARIABLES = ROBOT_BASE + ROBOT_STRIDE * N_ROBOTS
} ValueReference;

typedef struct {
    /* parameters */
    double tau, k_v;
    double radius[N_ROBOTS], v_max[N_ROBOTS];

    /* inputs */
    double x[N_ROBOTS], y[N_ROBOTS], theta[N_ROBOTS], v[N_ROBOTS], v_ref[N_ROBOTS];

    /* outputs: a cache of the kernel's result for the current inputs and
     * parameters, valid while outputs_valid is nonzero (every set clears it) */
    double v_new[N_ROBOTS], force[N_ROBOTS];
    int outputs_valid;
} ModelData;

#endif /* LVCA_CONFIG_H */
