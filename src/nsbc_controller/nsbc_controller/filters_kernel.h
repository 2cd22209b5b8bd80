/* The compiled step of nsbc_controller.filters.DiscreteFilter (transposed direct form II). State:
 * filters.FilterKernelState. */
#ifndef NSBC_CONTROLLER_FILTERS_KERNEL_H
#define NSBC_CONTROLLER_FILTERS_KERNEL_H

#include "discrete_time/kernel_io.h"

typedef struct {
    int present;
    Py_ssize_t n;      /* coefficients; the state has n - 1 */
    double *b, *a, *z;
} Filter;

static inline void filter_free(Filter *f) { free(f->b); free(f->a); free(f->z); memset(f, 0, sizeof(*f)); }

/* state: None (no filter) or a FilterKernelState */
static inline int filter_read(PyObject *state, Filter *f) {
    memset(f, 0, sizeof(*f));
    if (state == Py_None) return 0;
    Py_ssize_t n;
    if (kio_doubles(state, "b", &f->b, &n, -1) < 0) return -1;
    if (n < 1) {
        filter_free(f);
        PyErr_SetString(PyExc_ValueError, "kernel state: a filter has at least one coefficient");
        return -1;
    }
    if (kio_doubles(state, "a", &f->a, NULL, n) < 0 || kio_doubles(state, "z", &f->z, NULL, n - 1) < 0) {
        filter_free(f);
        return -1;
    }
    f->n = n;
    f->present = 1;
    return 0;
}

/* DiscreteFilter.step */
static inline double filter_step(Filter *f, double x) {
    double *z = f->z;
    const double *b = f->b, *a = f->a;
    Py_ssize_t n = f->n - 1;
    double y = b[0] * x + (n ? z[0] : 0.0);
    for (Py_ssize_t i = 0; i < n - 1; i++) z[i] = z[i + 1] + b[i + 1] * x - a[i + 1] * y;
    if (n) z[n - 1] = b[n] * x - a[n] * y;
    return y;
}

static inline PyObject *filter_export(const Filter *f) {
    if (!f->present) Py_RETURN_NONE;
    PyObject *d = PyDict_New();
    if (d == NULL) return NULL;
    if (kio_put_doubles(d, "b", f->b, f->n) < 0 || kio_put_doubles(d, "a", f->a, f->n) < 0
        || kio_put_doubles(d, "z", f->z, f->n - 1) < 0) {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}

#endif
