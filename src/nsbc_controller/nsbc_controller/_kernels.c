/* nsbc_controller._kernels: the package's compiled steps (filters_kernel.h, controller_kernel.h) run over a
 * series, for the per-core equality tests (test/test_controller_kernels.py): each function takes a core's
 * kernel_state() and its inputs, and returns the outputs of every step and the final state (a dict of the kernel
 * state's fields). The offline loop includes the same headers. */
#include "nsbc_controller/controller_kernel.h"

/* filter_run(state, samples) -> (outputs, final state) */
static PyObject *filter_run(PyObject *self, PyObject *args) {
    PyObject *state, *seq;
    if (!PyArg_ParseTuple(args, "OO", &state, &seq)) return NULL;
    Filter f;
    double *x;
    Py_ssize_t n;
    if (filter_read(state, &f) < 0) return NULL;
    if (!f.present) { PyErr_SetString(PyExc_ValueError, "filter_run: no filter"); return NULL; }
    if (kio_sequence(seq, "samples", &x, &n) < 0) { filter_free(&f); return NULL; }
    for (Py_ssize_t k = 0; k < n; k++) x[k] = filter_step(&f, x[k]);
    PyObject *r = kio_result(kio_tuple(x, n), filter_export(&f));
    free(x); filter_free(&f);
    return r;
}

/* controller_run(state, accelerations) -> ((command, feedforward, feedback, sigma, model acceleration) per step,
 * flat, final state); accelerations[k] answers step k */
static PyObject *controller_run(PyObject *self, PyObject *args) {
    PyObject *state, *seq;
    if (!PyArg_ParseTuple(args, "OO", &state, &seq)) return NULL;
    Controller c;
    double *acc, *out;
    Py_ssize_t n;
    if (controller_read(state, &c) < 0) return NULL;
    if (kio_sequence(seq, "accelerations", &acc, &n) < 0) { controller_free(&c); return NULL; }
    out = (double *)malloc(sizeof(double) * (size_t)(5 * n + 1));
    if (out == NULL) { free(acc); controller_free(&c); return PyErr_NoMemory(); }
    for (Py_ssize_t k = 0; k < n; k++) {
        ControllerAnswer a = controller_update(&c, (long)k, acc[k]);
        double *o = out + 5 * k;
        o[0] = a.command; o[1] = a.feedforward; o[2] = a.feedback; o[3] = a.nonlinear_signal;
        o[4] = a.model_acceleration;
    }
    PyObject *r = kio_result(kio_tuple(out, 5 * n), controller_export(&c));
    free(out); free(acc); controller_free(&c);
    return r;
}

static PyMethodDef methods[] = {
    {"filter_run", filter_run, METH_VARARGS, "filter_run(state, samples) -> (outputs, state)"},
    {"controller_run", controller_run, METH_VARARGS,
     "controller_run(state, accelerations) -> ((command, feedforward, feedback, sigma, model acc.) per step, state)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernels",
    "nsbc_controller's compiled steps over a series, for the per-core equality tests (see the C source).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
