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
 * Then the static obstacles (docs/method.md, "Static obstacles"), a fixed
 * capacity per build like N_ROBOTS (`--lvca-circles C --lvca-segments S`;
 * FMI 2 has no arrays): at OBSTACLE_BASE the counts n_circles and
 * n_segments, then N_CIRCLES blocks of CIRCLE_STRIDE ("circle<c>.<field>",
 * offsets co_*), then N_SEGMENTS blocks of SEGMENT_STRIDE
 * ("segment<s>.<field>", offsets so_*). Only the first n_circles circles and
 * n_segments segments are used; a polygon is its edges, an arena wall a
 * segment.
 */
#ifndef LVCA_CONFIG_H
#define LVCA_CONFIG_H

#define MODEL_IDENTIFIER    LVCA
#define MODEL_NAME          "LVCA"
#define N_ROBOTS            4
#define INSTANTIATION_TOKEN "{6d0e3c2a-8f4b-4e51-a7c9-000000000004}"

#define N_CIRCLES           4
#define N_SEGMENTS          8

#define ROBOT_BASE   5
#define ROBOT_STRIDE 14
#define CIRCLE_STRIDE  3
#define SEGMENT_STRIDE 4
#define OBSTACLE_BASE (ROBOT_BASE + ROBOT_STRIDE * N_ROBOTS)
#define CIRCLE_BASE   (OBSTACLE_BASE + 2)
#define SEGMENT_BASE  (CIRCLE_BASE + CIRCLE_STRIDE * N_CIRCLES)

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

/* Offsets inside an obstacle's block: parameters (variability=fixed), m */
typedef enum {
    co_cx = 0,   /* centre */
    co_cy = 1,
    co_r  = 2    /* radius, > 0 */
} CircleField;
typedef enum {
    so_ax = 0,   /* end a */
    so_ay = 1,
    so_bx = 2,   /* end b, |b - a| >= 1e-9 m (lvca.obstacles.MIN_SEGMENT) */
    so_by = 3
} SegmentField;

typedef enum {
    vr_time     = 0,   /* s, independent variable */

    /* parameters (causality=parameter, variability=fixed) */
    vr_tau      = 1,   /* s, time horizon, > 0, +inf allowed */
    vr_k_v      = 2,   /* N.s/m, haptic gain */
    vr_variant  = 3,   /* 0: the paper's filter, 1: the safe variant (lvca_safe.h) */
    vr_h        = 4,   /* s, the communication step the safe variant's bound assumes, > 0 */

    /* parameters: how many circles and segments are used, whole numbers
     * from 0 to N_CIRCLES and N_SEGMENTS (not vr_* entries: they follow the
     * robots, whose count the build sets) */
    vr_n_circles  = OBSTACLE_BASE,
    vr_n_segments = OBSTACLE_BASE + 1,

    N_VARIABLES = SEGMENT_BASE + SEGMENT_STRIDE * N_SEGMENTS
} ValueReference;

typedef struct {
    /* parameters */
    double tau, k_v, variant, h;
    double radius[N_ROBOTS], v_max[N_ROBOTS];
    double footprint_radius[N_ROBOTS], brake_lag[N_ROBOTS], brake_decel[N_ROBOTS];
    double brake_delay[N_ROBOTS], brake_creep[N_ROBOTS];
    /* the obstacles, rows as lvca_obstacles takes them (a capacity of 0
     * keeps one unused row: C has no empty arrays) */
    double n_circles, n_segments;
    double circles[CIRCLE_STRIDE * (N_CIRCLES > 0 ? N_CIRCLES : 1)];
    double segments[SEGMENT_STRIDE * (N_SEGMENTS > 0 ? N_SEGMENTS : 1)];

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
