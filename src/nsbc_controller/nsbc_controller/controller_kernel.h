/* The compiled step of nsbc_controller.controller.SignalBasedController (NSBC / IBC, paper Eq. 8, 14) for a
 * transport of one step. State: controller.SignalBasedControllerKernelState. */
#ifndef NSBC_CONTROLLER_CONTROLLER_KERNEL_H
#define NSBC_CONTROLLER_CONTROLLER_KERNEL_H

#include "nsbc_controller/filters_kernel.h"

typedef struct {
    Filter model, k_sigma, k_e;
    double *applied;               /* commands in flight, a ring: applied[head] is the oldest */
    Py_ssize_t n_applied, head;
    double *ff, *ref;
    Py_ssize_t n_ff, n_ref;
} Controller;

typedef struct { double command, feedforward, feedback, nonlinear_signal, model_acceleration; } ControllerAnswer;

static inline void controller_free(Controller *c) {
    filter_free(&c->model); filter_free(&c->k_sigma); filter_free(&c->k_e);
    free(c->applied); free(c->ff); free(c->ref);
    memset(c, 0, sizeof(*c));
}

static inline int controller_filter(PyObject *state, const char *name, Filter *f) {
    PyObject *v = kio_field(state, name);
    if (v == NULL) return -1;
    int rc = filter_read(v, f);
    Py_DECREF(v);
    return rc;
}

static inline int controller_read(PyObject *state, Controller *c) {
    memset(c, 0, sizeof(*c));
    if (controller_filter(state, "model", &c->model) < 0 || controller_filter(state, "k_sigma", &c->k_sigma) < 0
        || controller_filter(state, "k_e", &c->k_e) < 0
        || kio_doubles(state, "applied", &c->applied, &c->n_applied, -1) < 0
        || kio_doubles(state, "feedforward", &c->ff, &c->n_ff, -1) < 0
        || kio_doubles(state, "reference", &c->ref, &c->n_ref, -1) < 0) {
        controller_free(c);
        return -1;
    }
    if (!c->model.present || c->n_applied < 1) {
        controller_free(c);
        PyErr_SetString(PyExc_ValueError, "kernel state: a controller needs its model filter and a command in flight");
        return -1;
    }
    return 0;
}

/* SignalBasedController.update(step, measured_acceleration): the command for step + 1 */
static inline ControllerAnswer controller_update(Controller *c, long step, double measured_acceleration) {
    ControllerAnswer r;
    r.model_acceleration = filter_step(&c->model, c->applied[c->head]);
    double sigma = measured_acceleration - r.model_acceleration;
    double ref = step < c->n_ref ? c->ref[step] : 0.0;
    double feedback = c->k_sigma.present ? filter_step(&c->k_sigma, sigma) : 0.0;
    if (c->k_e.present) feedback += filter_step(&c->k_e, ref - measured_acceleration);
    long target = step + 1;
    double ff = target < c->n_ff ? c->ff[target] : 0.0;
    r.command = ff + feedback;
    c->applied[c->head] = r.command;
    c->head = (c->head + 1) % c->n_applied;
    r.feedforward = ff;
    r.feedback = feedback;
    r.nonlinear_signal = sigma;
    return r;
}

static inline PyObject *controller_export(const Controller *c) {
    PyObject *d = PyDict_New();
    if (d == NULL) return NULL;
    if (kio_put(d, "model", filter_export(&c->model)) < 0 || kio_put(d, "k_sigma", filter_export(&c->k_sigma)) < 0
        || kio_put(d, "k_e", filter_export(&c->k_e)) < 0
        || kio_put(d, "applied", kio_ring(c->applied, c->n_applied, c->head)) < 0
        || kio_put_doubles(d, "feedforward", c->ff, c->n_ff) < 0
        || kio_put_doubles(d, "reference", c->ref, c->n_ref) < 0) {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}

#endif
