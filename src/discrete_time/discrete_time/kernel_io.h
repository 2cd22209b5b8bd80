/* How the compiled kernels of the cores read their state and hand it back (CPython API, header only).
 *
 * Every core with a compiled step (a spring, the hold integrator, the Eq. 6 fusion, a filter, the controller, the
 * table, the interlocks' fast path) describes its state as a named structure: a frozen dataclass returned by its
 * kernel_state(). A kernel reads it field by field by name (kio_*) and, for the per-core equality tests, hands its
 * state back as a dict with the same field names (kio_put_*), so a field renamed on one side fails loudly.
 *
 * Included by the kernels beside their cores (the <module>_kernel.h files of numerical_structure, nsbc_controller
 * and table_plant) and by the offline loop, as "discrete_time/kernel_io.h": the include directory is the one
 * holding the package (discrete_time.kernel_build finds it).
 */
#ifndef DISCRETE_TIME_KERNEL_IO_H
#define DISCRETE_TIME_KERNEL_IO_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdlib.h>
#include <string.h>

/* The field `name` of `state` (a new reference), or NULL with an error naming the structure and the field. */
static inline PyObject *kio_field(PyObject *state, const char *name) {
    PyObject *v = PyObject_GetAttrString(state, name);
    if (v == NULL) {
        PyErr_Clear();
        PyErr_Format(PyExc_AttributeError, "kernel state %s has no field %s", Py_TYPE(state)->tp_name, name);
    }
    return v;
}

static inline int kio_double(PyObject *state, const char *name, double *out) {
    PyObject *v = kio_field(state, name);
    if (v == NULL) return -1;
    *out = PyFloat_AsDouble(v);
    Py_DECREF(v);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

static inline int kio_long(PyObject *state, const char *name, long *out) {
    PyObject *v = kio_field(state, name);
    if (v == NULL) return -1;
    *out = PyLong_AsLong(v);
    Py_DECREF(v);
    return (*out == -1 && PyErr_Occurred()) ? -1 : 0;
}

/* A sequence of floats into a malloc'ed buffer (at least one element allocated). */
static inline int kio_sequence(PyObject *seq, const char *what, double **out, Py_ssize_t *len) {
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast == NULL) return -1;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(fast);
    double *buf = (double *)malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
    if (buf == NULL) { Py_DECREF(fast); PyErr_NoMemory(); return -1; }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; i < n; i++) {
        buf[i] = PyFloat_AsDouble(items[i]);
        if (buf[i] == -1.0 && PyErr_Occurred()) { free(buf); Py_DECREF(fast); return -1; }
    }
    Py_DECREF(fast);
    *out = buf;
    *len = n;
    return 0;
}

/* The field `name`, a sequence of floats; `expected` >= 0 checks its length. */
static inline int kio_doubles(PyObject *state, const char *name, double **out, Py_ssize_t *len, Py_ssize_t expected) {
    PyObject *v = kio_field(state, name);
    if (v == NULL) return -1;
    Py_ssize_t n = 0;
    int rc = kio_sequence(v, name, out, &n);
    Py_DECREF(v);
    if (rc < 0) return -1;
    if (expected >= 0 && n != expected) {
        free(*out);
        *out = NULL;
        PyErr_Format(PyExc_ValueError, "kernel state %s: field %s has %zd values, expected %zd",
                     Py_TYPE(state)->tp_name, name, n, expected);
        return -1;
    }
    if (len != NULL) *len = n;
    return 0;
}

/* ---- handing a state back: a dict keyed by the structure's field names ---------------------------------- */

static inline PyObject *kio_tuple(const double *v, Py_ssize_t n) {
    PyObject *t = PyTuple_New(n);
    if (t == NULL) return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *f = PyFloat_FromDouble(v[i]);
        if (f == NULL) { Py_DECREF(t); return NULL; }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

/* Puts `value` (a new reference, stolen; NULL passes an error on) under `name`. */
static inline int kio_put(PyObject *dict, const char *name, PyObject *value) {
    if (value == NULL) return -1;
    int rc = PyDict_SetItemString(dict, name, value);
    Py_DECREF(value);
    return rc;
}

static inline int kio_put_double(PyObject *dict, const char *name, double v) {
    return kio_put(dict, name, PyFloat_FromDouble(v));
}

static inline int kio_put_long(PyObject *dict, const char *name, long v) {
    return kio_put(dict, name, PyLong_FromLong(v));
}

static inline int kio_put_doubles(PyObject *dict, const char *name, const double *v, Py_ssize_t n) {
    return kio_put(dict, name, kio_tuple(v, n));
}

/* The values of a ring buffer, oldest first (head: the oldest). */
static inline PyObject *kio_ring(const double *v, Py_ssize_t n, Py_ssize_t head) {
    PyObject *t = PyTuple_New(n);
    if (t == NULL) return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *f = PyFloat_FromDouble(v[(head + i) % n]);
        if (f == NULL) { Py_DECREF(t); return NULL; }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

/* ---- the answers of a package's _kernels test functions ------------------------------------------------- */

/* (outputs, state), both new references stolen (NULL passes an error on). */
static inline PyObject *kio_result(PyObject *outputs, PyObject *state) {
    if (outputs == NULL || state == NULL) { Py_XDECREF(outputs); Py_XDECREF(state); return NULL; }
    PyObject *r = PyTuple_Pack(2, outputs, state);
    Py_DECREF(outputs);
    Py_DECREF(state);
    return r;
}

/* (steps, outputs, state), the same with the steps a kernel took before it stopped. */
static inline PyObject *kio_counted_result(Py_ssize_t steps, PyObject *outputs, PyObject *state) {
    if (outputs == NULL || state == NULL) { Py_XDECREF(outputs); Py_XDECREF(state); return NULL; }
    PyObject *r = Py_BuildValue("(nOO)", steps, outputs, state);
    Py_DECREF(outputs);
    Py_DECREF(state);
    return r;
}

#endif
