/* The compiled step of numerical_structure.velocity.VelocityFusion (paper Eq. 6). State:
 * velocity.VelocityFusionKernelState. */
#ifndef NUMERICAL_STRUCTURE_VELOCITY_KERNEL_H
#define NUMERICAL_STRUCTURE_VELOCITY_KERNEL_H

#include "discrete_time/kernel_io.h"

typedef struct { double alpha, gain_d, gain_a, v, y_prev; } Fusion;

static inline int fusion_read(PyObject *state, Fusion *f) {
    memset(f, 0, sizeof(*f));
    return (kio_double(state, "alpha", &f->alpha) < 0 || kio_double(state, "gain_d", &f->gain_d) < 0
            || kio_double(state, "gain_a", &f->gain_a) < 0 || kio_double(state, "v", &f->v) < 0
            || kio_double(state, "y_prev", &f->y_prev) < 0) ? -1 : 0;
}

/* VelocityFusion.update */
static inline double fusion_update(Fusion *f, double y, double a) {
    f->v = f->alpha * f->v + f->gain_d * (y - f->y_prev) + f->gain_a * a;
    f->y_prev = y;
    return f->v;
}

static inline PyObject *fusion_export(const Fusion *f) {
    PyObject *d = PyDict_New();
    if (d == NULL) return NULL;
    if (kio_put_double(d, "alpha", f->alpha) < 0 || kio_put_double(d, "gain_d", f->gain_d) < 0
        || kio_put_double(d, "gain_a", f->gain_a) < 0 || kio_put_double(d, "v", f->v) < 0
        || kio_put_double(d, "y_prev", f->y_prev) < 0) {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}

#endif
