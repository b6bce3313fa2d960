/* fmi_plant.h - one plant's FMI co-simulation calls as the C loops see them: the function types
 * (FMI 2.0 and 3.0) and plant_t, the record orchestrator/fastcall.py fills (PlantRecord) for each
 * plant. Shared by fastcall.c (the per-phase loop) and step.h (the one-call step). */
#ifndef LVCA_FMI_PLANT_H
#define LVCA_FMI_PLANT_H

#include <stdbool.h>
#include <stddef.h>

typedef int (*get2_t)(void *, const unsigned *, size_t, double *);
typedef int (*set2_t)(void *, const unsigned *, size_t, const double *);
typedef int (*do2_t)(void *, double, double, int);
typedef int (*get3_t)(void *, const unsigned *, size_t, double *, size_t);
typedef int (*set3_t)(void *, const unsigned *, size_t, const double *, size_t);
typedef int (*do3_t)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    int fmi_version;          /* 2 or 3 */
    void *instance;
    void *get, *set, *do_step;
    const unsigned *vr_out;
    size_t n_out;
    double *out;
    const unsigned *vr_in;
    size_t n_in;
    const double *in;
} plant_t;

/* Returned in *status when an FMI 3 FMU asks to terminate the simulation. */
#define TERMINATE_REQUESTED 100

#endif
