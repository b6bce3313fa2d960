/*
 * lvca_safe.h - the safe variant's last-resort pass, plain C99.
 *
 * After the paper filter's cut (lvca_solve, lvca_obstacles_apply), each
 * robot may command a speed only if, after one more step at it, it can
 * still stop within its share of every footprint gap by its plant's braking
 * model; a held robot brakes against its measured motion, then holds the
 * place where it settled (docs/method.md, "The safe variant").
 *
 * The numpy reference is lvca/safe_reference.py (solve): this file repeats
 * its operations in the same order, so that every output is bit-identical
 * (the tests compare the bytes). Same build rules as lvca_kernel.h
 * (-ffp-contract=off, never -ffast-math); the only libm calls are sqrt and
 * the headings' cos and sin (lvca_headings).
 *
 * Units: positions, footprints, anchors, shares m; headings rad; speeds,
 * v_ref, v_max, v_paper, bounds, creep m/s; h, lag, delay s; decel m/s^2
 * (INFINITY for no limit).
 *
 * Arrays: n contiguous doubles per robot (robot i at [i]); anchor is (n, 2)
 * row-major (anchor[2 i], anchor[2 i + 1]), anchored n bytes (0 or 1).
 * Outputs must not alias inputs.
 */
#ifndef LVCA_SAFE_H
#define LVCA_SAFE_H

#include <stddef.h>
#include <stdint.h>

#include "lvca_kernel.h"
#include "lvca_obstacles.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Modes of a robot after the pass (lvca.safe.MODES, safe_reference.FREE...). */
#define LVCA_SAFE_FREE 0         /* not cut */
#define LVCA_SAFE_PAPER 1        /* the paper's cut binds */
#define LVCA_SAFE_LAST_RESORT 2  /* the stopping bound binds */
#define LVCA_SAFE_ESCAPE 3       /* a gap is already short: only moving away */
#define LVCA_SAFE_BRAKE 4        /* held: braking against the measured motion */
#define LVCA_SAFE_ANCHOR 5       /* held at the place it settled */

/* Constants of the pass, as safe_reference's. */
#define LVCA_SAFE_MARGIN 0.005   /* m, added to every footprint gap's reserve */
#define LVCA_SAFE_HOLD_KP 2.0    /* 1/s, the anchored hold's position gain */
#define LVCA_SAFE_HOLD_KD_MAX 2.0  /* -, its ceiling on a lagging plant (safe_reference.hold_gain) */
#define LVCA_SAFE_HOLD_KD 0.9    /* -, the hold's gain on the measured speed */

/* Fields of lvca_safe_find_bad_input (the inputs the paper filter does not
 * check), in argument order. */
#define LVCA_SAFE_FIELD_NONE -1
#define LVCA_SAFE_FIELD_H 0          /* > 0 and finite */
#define LVCA_SAFE_FIELD_FOOTPRINT 1  /* > 0 and finite */
#define LVCA_SAFE_FIELD_LAG 2        /* >= 0 and finite */
#define LVCA_SAFE_FIELD_DECEL 3      /* > 0 (INFINITY allowed) */
#define LVCA_SAFE_FIELD_DELAY 4      /* >= 0 and finite */
#define LVCA_SAFE_FIELD_CREEP 5      /* >= 0 and finite */
#define LVCA_SAFE_FIELD_N 6          /* n < 0 */

/* Robots from which the pass sorts them into columns and, for each, scans
 * only the neighbours near enough to bind (below: every pair). */
#define LVCA_SAFE_SCAN_MIN 33

/* The scratch bytes of a pass with n robots (any alignment is fine: the
 * pass aligns the buffer itself): an integer constant expression when n is
 * one, so that the LVCA FMU can size a static buffer. */
#define LVCA_SAFE_SCRATCH_BYTES(n) (72L + 121L * (n))
size_t lvca_safe_scratch_size(int n);

/* The first bad value among h, footprint, lag, decel, delay, creep (robot
 * by robot within a field): its LVCA_SAFE_FIELD_*, *index the robot (0 for
 * h and n). The paper filter's inputs (positions, headings, speeds, v_ref,
 * v_max) are lvca_find_bad_input's. */
int lvca_safe_find_bad_input(int n, double h, const double *footprint, const double *lag,
                             const double *decel, const double *delay, const double *creep,
                             int *index);

/* The pass of one snapshot (safe_reference.solve):
 *
 *   inputs  x, y, theta, v, v_ref, v_max: as lvca_solve's (checked by the
 *           caller); v_paper: the paper filter's v_new (its magnitude is
 *           what the pass bounds); h: the communication step; footprint,
 *           lag, decel, delay, creep: the robots' real radii and braking
 *           models; ob: the static obstacles (NULL for none);
 *   state   anchor, anchored: the hold's memory, updated in place;
 *   outputs v_new (m/s), mode (LVCA_SAFE_*), share (m, INFINITY for no
 *           constraint), bound (m/s, INFINITY for none; 0 when held); mode,
 *           share and bound may be NULL when not wanted.
 *
 * scratch: at least lvca_safe_scratch_size(n) bytes, or NULL for the call
 * to allocate its own. From LVCA_SAFE_SCAN_MIN robots the pairs that cannot
 * bind are skipped (docs/method.md; the result is the all-pairs one bit for
 * bit), unless a stopping distance or reserve is infinite or a coordinate
 * beyond 1e150 m, where every pair is evaluated (a NaN share must reach the
 * minimum as the reference's does).
 *
 * *evaluated (if not NULL) receives the number of (robot, robot)
 * constraints evaluated (a pair is two; n (n - 1) for all pairs).
 * The pass keeps no global state: reentrant with distinct scratch buffers.
 *
 * Returns LVCA_OK, LVCA_ERR_INPUT (a bad value of lvca_safe_find_bad_input;
 * nothing written) or LVCA_ERR_NOMEM (scratch NULL and malloc failed). */
int lvca_safe_solve(int n, const double *x, const double *y, const double *theta,
                    const double *v, const double *v_ref, const double *v_max,
                    const double *v_paper, double h, const double *footprint,
                    const double *lag, const double *decel, const double *delay,
                    const double *creep, const lvca_obstacles *ob, double *anchor,
                    unsigned char *anchored, double *v_new, int8_t *mode, double *share,
                    double *bound, void *scratch, long long *evaluated);

#ifdef __cplusplus
}
#endif

#endif /* LVCA_SAFE_H */
