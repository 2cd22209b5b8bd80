/* The compiled step of numerical_structure.springs (LinearSpring, ParallelElastoPlasticSpring): the same
 * arithmetic as the Python laws, operation for operation. State: springs.SpringKernelState. */
#ifndef NUMERICAL_STRUCTURE_SPRINGS_KERNEL_H
#define NUMERICAL_STRUCTURE_SPRINGS_KERNEL_H

#include "discrete_time/kernel_io.h"

enum { SPRING_NONE = 0, SPRING_LINEAR = 1, SPRING_PARALLEL = 2 };

typedef struct {
    int law;
    double k1, k_lin, delta, q;
    Py_ssize_t ne;
    double *w, *lim, *z;
} Spring;

static inline double spring_excess(const Spring *s) { return s->law == SPRING_PARALLEL ? s->q : 0.0; }

/* ParallelElastoPlasticSpring.stays_elastic */
static inline int spring_stays_elastic(const Spring *s, double delta) {
    if (s->law != SPRING_PARALLEL) return 1;
    double inc = delta - s->delta;
    for (Py_ssize_t i = 0; i < s->ne; i++) {
        double zi = s->z[i] + inc;
        if (!(-s->lim[i] <= zi && zi <= s->lim[i])) return 0;
    }
    return 1;
}

/* ParallelElastoPlasticSpring.update (the force is not needed: the callers take k1 delta + excess) */
static inline void spring_update(Spring *s, double delta) {
    if (s->law != SPRING_PARALLEL) return;        /* linear: no state */
    double inc = delta - s->delta;
    double q = 0.0;
    for (Py_ssize_t i = 0; i < s->ne; i++) {
        double zi = s->z[i] + inc;
        if (zi > s->lim[i]) zi = s->lim[i];
        else if (zi < -s->lim[i]) zi = -s->lim[i];
        s->z[i] = zi;
        q += s->w[i] * (zi - delta);
    }
    s->delta = delta;
    s->q = q;
}

static inline void spring_free(Spring *s) { free(s->w); free(s->lim); free(s->z); memset(s, 0, sizeof(*s)); }

/* state: None (no spring) or a SpringKernelState */
static inline int spring_read(PyObject *state, Spring *s) {
    memset(s, 0, sizeof(*s));
    if (state == Py_None) return 0;
    PyObject *law = kio_field(state, "law");
    if (law == NULL) return -1;
    const char *name = PyUnicode_AsUTF8(law);
    if (name != NULL && strcmp(name, "linear") == 0) s->law = SPRING_LINEAR;
    else if (name != NULL && strcmp(name, "parallel") == 0) s->law = SPRING_PARALLEL;
    else if (name != NULL) PyErr_Format(PyExc_ValueError, "kernel state: spring law %s has no compiled form", name);
    Py_DECREF(law);
    if (PyErr_Occurred()) return -1;
    Py_ssize_t ne;
    if (kio_double(state, "k1", &s->k1) < 0 || kio_double(state, "k_lin", &s->k_lin) < 0
        || kio_double(state, "delta", &s->delta) < 0 || kio_double(state, "q", &s->q) < 0
        || kio_doubles(state, "weights", &s->w, &ne, -1) < 0 || kio_doubles(state, "limits", &s->lim, NULL, ne) < 0
        || kio_doubles(state, "z", &s->z, NULL, ne) < 0) {
        spring_free(s);
        return -1;
    }
    s->ne = ne;
    return 0;
}

/* The state as springs.SpringKernelState's fields (a new dict), or None without a spring. */
static inline PyObject *spring_export(const Spring *s) {
    if (s->law == SPRING_NONE) Py_RETURN_NONE;
    PyObject *d = PyDict_New();
    if (d == NULL) return NULL;
    if (kio_put(d, "law", PyUnicode_FromString(s->law == SPRING_LINEAR ? "linear" : "parallel")) < 0
        || kio_put_double(d, "k1", s->k1) < 0 || kio_put_double(d, "k_lin", s->k_lin) < 0
        || kio_put_doubles(d, "weights", s->w, s->ne) < 0 || kio_put_doubles(d, "limits", s->lim, s->ne) < 0
        || kio_put_doubles(d, "z", s->z, s->ne) < 0 || kio_put_double(d, "delta", s->delta) < 0
        || kio_put_double(d, "q", s->q) < 0) {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}

#endif
