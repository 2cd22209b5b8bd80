/* table_plant._kernels: the package's compiled steps (models_kernel.h, safety_kernel.h) run over a series, for the
 * per-core equality tests (test/test_plant_kernels.py): each function takes a core's kernel_state() and its
 * inputs, and returns the outputs of every step and the final state (a dict of the kernel state's fields). The
 * offline loop includes the same headers. */
#include "table_plant/models_kernel.h"
#include "table_plant/safety_kernel.h"

/* plant_run(state, commands, disturbances, noise_displacement, noise_acceleration) -> (steps done, (measured
 * displacement, measured acceleration, drift, restoring force) per step done, flat, final state); it stops after
 * a step that ends beyond the stroke (not counted as done) */
static PyObject *plant_run(PyObject *self, PyObject *args) {
    PyObject *state, *seqs[4];
    if (!PyArg_ParseTuple(args, "OOOOO", &state, &seqs[0], &seqs[1], &seqs[2], &seqs[3])) return NULL;
    static const char *names[4] = {"commands", "disturbances", "noise_displacement", "noise_acceleration"};
    Plant p;
    double *in[4] = {NULL, NULL, NULL, NULL}, *out = NULL;
    Py_ssize_t len[4], k = 0;
    PyObject *r = NULL;
    if (plant_read(state, &p) < 0) return NULL;
    for (int i = 0; i < 4; i++)
        if (kio_sequence(seqs[i], names[i], &in[i], &len[i]) < 0) goto end;
    if (len[1] != len[0] || len[2] != len[0] || len[3] != len[0]) {
        PyErr_SetString(PyExc_ValueError, "plant_run: one disturbance and one noise value per command");
        goto end;
    }
    out = (double *)malloc(sizeof(double) * (size_t)(4 * len[0] + 1));
    if (out == NULL) { PyErr_NoMemory(); goto end; }
    for (k = 0; k < len[0]; k++) {
        PlantOutput o;
        if (plant_step(&p, in[0][k], in[1][k], in[2][k], in[3][k], &o)) break;
        out[4 * k] = o.displacement; out[4 * k + 1] = o.acceleration; out[4 * k + 2] = o.drift;
        out[4 * k + 3] = o.restoring_force;
    }
    r = kio_counted_result(k, kio_tuple(out, 4 * k), plant_export(&p));
end:
    for (int i = 0; i < 4; i++) free(in[i]);
    free(out); plant_free(&p);
    return r;
}

/* monitor_run(state, inputs, outputs) -> (steps inside the fast path, velocities of those steps, final state);
 * inputs flat (command, disturbance, feedback, sigma) per step, outputs flat (displacement, acceleration) per
 * step; a step is inside when both its inputs and its outputs are */
static PyObject *monitor_run(PyObject *self, PyObject *args) {
    PyObject *state, *iseq, *oseq;
    if (!PyArg_ParseTuple(args, "OOO", &state, &iseq, &oseq)) return NULL;
    Monitor m;
    double *in = NULL, *o = NULL, *vel = NULL;
    Py_ssize_t ni, no, k = 0;
    PyObject *r = NULL;
    if (monitor_read(state, &m) < 0) return NULL;
    if (kio_sequence(iseq, "inputs", &in, &ni) < 0 || kio_sequence(oseq, "outputs", &o, &no) < 0) goto end;
    if (ni % 4 || no % 2 || ni / 4 != no / 2) {
        PyErr_SetString(PyExc_ValueError, "monitor_run: 4 inputs and 2 outputs per step");
        goto end;
    }
    vel = (double *)malloc(sizeof(double) * (size_t)(no / 2 + 1));
    if (vel == NULL) { PyErr_NoMemory(); goto end; }
    for (k = 0; k < no / 2; k++) {
        const double *x = in + 4 * k;
        if (!monitor_inputs_inside(&m, x[0], x[1], x[2], x[3])) break;
        if (!monitor_outputs_inside(&m, o[2 * k], o[2 * k + 1])) break;
        vel[k] = m.velocity;
    }
    r = kio_counted_result(k, kio_tuple(vel, k), monitor_export(&m));
end:
    free(in); free(o); free(vel);
    return r;
}

static PyMethodDef methods[] = {
    {"plant_run", plant_run, METH_VARARGS,
     "plant_run(state, commands, disturbances, noise_d, noise_a) -> (steps done, outputs per step, state)"},
    {"monitor_run", monitor_run, METH_VARARGS,
     "monitor_run(state, inputs, outputs) -> (steps inside the fast path, velocities, state)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernels",
    "table_plant's compiled steps over a series, for the per-core equality tests (see the C source).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
