/* The compiled step of numerical_structure.sdof.SDOFStructure (the paper's SDOF under the table's motion,
 * ramping over the step). State: sdof.SDOFKernelState. */
#ifndef NUMERICAL_STRUCTURE_SDOF_KERNEL_H
#define NUMERICAL_STRUCTURE_SDOF_KERNEL_H

#include "numerical_structure/integrator_kernel.h"

typedef struct {
    Integrator integrator;
    double previous_displacement, previous_velocity;   /* the table's motion at the step before */
    double c1;
} Sdof;

typedef struct { double force, drift, restoring_force; } SdofResponse;

static inline void sdof_free(Sdof *s) { integrator_free(&s->integrator); }

static inline int sdof_read(PyObject *state, Sdof *s) {
    memset(s, 0, sizeof(*s));
    if (kio_double(state, "previous_displacement", &s->previous_displacement) < 0
        || kio_double(state, "previous_velocity", &s->previous_velocity) < 0 || kio_double(state, "c1", &s->c1) < 0)
        return -1;
    PyObject *g = kio_field(state, "integrator");
    if (g == NULL) return -1;
    int rc = integrator_read(g, &s->integrator);
    Py_DECREF(g);
    if (rc < 0) return -1;
    if (s->integrator.n != 2 || s->integrator.m != 2) {
        sdof_free(s);
        PyErr_SetString(PyExc_ValueError, "kernel state: an SDOF integrator has states (y1, v1), inputs (y0, v0)");
        return -1;
    }
    return 0;
}

/* SDOFStructure.step */
static inline SdofResponse sdof_step(Sdof *s, double table_displacement, double table_velocity) {
    Integrator *g = &s->integrator;
    double table[2] = {table_displacement, table_velocity};
    double start[2] = {s->previous_displacement, s->previous_velocity};
    const double *x = integrator_step(g, table, start);
    s->previous_displacement = table_displacement;
    s->previous_velocity = table_velocity;
    SdofResponse r;
    r.drift = x[0] - table_displacement;
    r.restoring_force = g->spring.k1 * r.drift + spring_excess(&g->spring);
    r.force = s->c1 * (x[1] - table_velocity) + r.restoring_force;
    return r;
}

static inline PyObject *sdof_export(const Sdof *s) {
    PyObject *d = PyDict_New();
    if (d == NULL) return NULL;
    if (kio_put(d, "integrator", integrator_export(&s->integrator)) < 0
        || kio_put_double(d, "previous_displacement", s->previous_displacement) < 0
        || kio_put_double(d, "previous_velocity", s->previous_velocity) < 0 || kio_put_double(d, "c1", s->c1) < 0) {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}

#endif
