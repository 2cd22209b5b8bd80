/* numerical_structure._kernels: the package's compiled steps (springs_kernel.h, integrator_kernel.h,
 * velocity_kernel.h, sdof_kernel.h) run over a series, for the per-core equality tests
 * (test/test_structure_kernels.py): each function takes a core's kernel_state() and its inputs, and returns the
 * outputs of every step and the final state (a dict of the kernel state's fields). The offline loop includes the
 * same headers. */
#include "numerical_structure/sdof_kernel.h"
#include "numerical_structure/velocity_kernel.h"

/* spring_run(state, deltas) -> ((stays_elastic, excess) per step, final state) */
static PyObject *spring_run(PyObject *self, PyObject *args) {
    PyObject *state, *seq;
    if (!PyArg_ParseTuple(args, "OO", &state, &seq)) return NULL;
    Spring s;
    double *deltas, *out = NULL;
    Py_ssize_t n;
    if (spring_read(state, &s) < 0) return NULL;
    if (kio_sequence(seq, "deltas", &deltas, &n) < 0) { spring_free(&s); return NULL; }
    out = (double *)malloc(sizeof(double) * (size_t)(2 * n + 1));
    if (out == NULL) { free(deltas); spring_free(&s); return PyErr_NoMemory(); }
    for (Py_ssize_t k = 0; k < n; k++) {
        out[2 * k] = spring_stays_elastic(&s, deltas[k]);
        spring_update(&s, deltas[k]);
        out[2 * k + 1] = spring_excess(&s);
    }
    PyObject *r = kio_result(kio_tuple(out, 2 * n), spring_export(&s));
    free(out); free(deltas); spring_free(&s);
    return r;
}

/* integrator_run(state, inputs, starts) -> (states of every step, flat, final state); inputs and starts flat,
 * steps x n_inputs, starts None for inputs held over each step */
static PyObject *integrator_run(PyObject *self, PyObject *args) {
    PyObject *state, *useq, *sseq;
    if (!PyArg_ParseTuple(args, "OOO", &state, &useq, &sseq)) return NULL;
    Integrator g;
    double *u = NULL, *us = NULL, *out = NULL;
    Py_ssize_t nu, ns = 0;
    PyObject *r = NULL;
    if (integrator_read(state, &g) < 0) return NULL;
    if (kio_sequence(useq, "inputs", &u, &nu) < 0) goto end;
    if (sseq != Py_None && kio_sequence(sseq, "starts", &us, &ns) < 0) goto end;
    if (g.m == 0 || nu % g.m || (us != NULL && ns != nu)) {
        PyErr_SetString(PyExc_ValueError, "integrator_run: inputs (and starts) are steps x n_inputs");
        goto end;
    }
    Py_ssize_t steps = nu / g.m;
    out = (double *)malloc(sizeof(double) * (size_t)(steps * g.n + 1));
    if (out == NULL) { PyErr_NoMemory(); goto end; }
    for (Py_ssize_t k = 0; k < steps; k++) {
        const double *x = integrator_step(&g, u + k * g.m, us == NULL ? NULL : us + k * g.m);
        memcpy(out + k * g.n, x, sizeof(double) * (size_t)g.n);
    }
    r = kio_result(kio_tuple(out, steps * g.n), integrator_export(&g));
end:
    free(u); free(us); free(out); integrator_free(&g);
    return r;
}

/* fusion_run(state, displacements, accelerations) -> (velocities, final state) */
static PyObject *fusion_run(PyObject *self, PyObject *args) {
    PyObject *state, *yseq, *aseq;
    if (!PyArg_ParseTuple(args, "OOO", &state, &yseq, &aseq)) return NULL;
    Fusion f;
    double *y = NULL, *a = NULL;
    Py_ssize_t ny, na;
    PyObject *r = NULL;
    if (fusion_read(state, &f) < 0) return NULL;
    if (kio_sequence(yseq, "displacements", &y, &ny) < 0 || kio_sequence(aseq, "accelerations", &a, &na) < 0)
        goto end;
    if (ny != na) { PyErr_SetString(PyExc_ValueError, "fusion_run: as many accelerations as displacements"); goto end; }
    for (Py_ssize_t k = 0; k < ny; k++) y[k] = fusion_update(&f, y[k], a[k]);
    r = kio_result(kio_tuple(y, ny), fusion_export(&f));
end:
    free(y); free(a);
    return r;
}

/* sdof_run(state, displacements, velocities) -> ((force, drift, restoring force) per step, flat, final state) */
static PyObject *sdof_run(PyObject *self, PyObject *args) {
    PyObject *state, *yseq, *vseq;
    if (!PyArg_ParseTuple(args, "OOO", &state, &yseq, &vseq)) return NULL;
    Sdof s;
    double *y = NULL, *v = NULL, *out = NULL;
    Py_ssize_t ny, nv;
    PyObject *r = NULL;
    if (sdof_read(state, &s) < 0) return NULL;
    if (kio_sequence(yseq, "displacements", &y, &ny) < 0 || kio_sequence(vseq, "velocities", &v, &nv) < 0) goto end;
    if (ny != nv) { PyErr_SetString(PyExc_ValueError, "sdof_run: as many velocities as displacements"); goto end; }
    out = (double *)malloc(sizeof(double) * (size_t)(3 * ny + 1));
    if (out == NULL) { PyErr_NoMemory(); goto end; }
    for (Py_ssize_t k = 0; k < ny; k++) {
        SdofResponse resp = sdof_step(&s, y[k], v[k]);
        out[3 * k] = resp.force;
        out[3 * k + 1] = resp.drift;
        out[3 * k + 2] = resp.restoring_force;
    }
    r = kio_result(kio_tuple(out, 3 * ny), sdof_export(&s));
end:
    free(y); free(v); free(out); sdof_free(&s);
    return r;
}

static PyMethodDef methods[] = {
    {"spring_run", spring_run, METH_VARARGS, "spring_run(state, deltas) -> ((stays_elastic, excess) per step, state)"},
    {"integrator_run", integrator_run, METH_VARARGS,
     "integrator_run(state, inputs, starts) -> (states of every step, state); inputs flat, starts flat or None"},
    {"fusion_run", fusion_run, METH_VARARGS, "fusion_run(state, displacements, accelerations) -> (velocities, state)"},
    {"sdof_run", sdof_run, METH_VARARGS,
     "sdof_run(state, displacements, velocities) -> ((force, drift, restoring force) per step, state)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernels",
    "numerical_structure's compiled steps over a series, for the per-core equality tests (see the C source).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
