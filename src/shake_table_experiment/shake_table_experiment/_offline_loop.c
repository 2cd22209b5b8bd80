/* The offline simulation's step loop, compiled: simulation.simulate's loop for the cases it covers.
 *
 * It composes the cores' compiled steps, each kept beside its core and tested against it on its own (bit for
 * bit, every state variable): table_plant/models_kernel.h (the table), table_plant/safety_kernel.h (the
 * interlocks' fast path), numerical_structure/velocity_kernel.h (Eq. 6) and sdof_kernel.h (the SDOF structure
 * on its hold integrator and spring), nsbc_controller/controller_kernel.h (NSBC / IBC). What is here is only the
 * lockstep order of table_plant.loop.ExperimentLoop and the record of each step; test_compiled_loop.py compares
 * the whole loop with the Python one.
 *
 * It covers only a run in which nothing but that happens. At the first step that would leave it (a value beyond a
 * limit or not finite, the stroke), it stops and returns the step: the caller then runs the case through the
 * Python loop, which trips, ramps and reports exactly as the graph does. Built with -ffp-contract=off: a fused
 * multiply-add would round differently from Python's float arithmetic.
 *
 * run(spec, out) -> (steps_done, plant_yielded_steps, structure_yielded_steps); spec is a compiled.LoopSpec, out
 * a writable C-contiguous float64 buffer of 10 x steps (the rows of compiled.ROWS).
 */
#include "table_plant/models_kernel.h"
#include "table_plant/safety_kernel.h"
#include "numerical_structure/sdof_kernel.h"
#include "numerical_structure/velocity_kernel.h"
#include "nsbc_controller/controller_kernel.h"

enum { R_ACC, R_DISP, R_CMD, R_FF, R_FB, R_UD, R_DRIFT, R_FK, R_SIGMA, R_FORCE, N_ROWS };

typedef struct {
    long steps, nde;
    double k0b, initial_command;
    double *noise_d, *noise_a;     /* one value per step, or none */
    Py_ssize_t n_noise;
    Plant plant;
    Monitor monitor;
    Controller controller;
    Sdof structure;                /* NDE only */
    Fusion structure_fusion;       /* NDE only */
} Loop;

static void loop_free(Loop *L) {
    free(L->noise_d); free(L->noise_a);
    plant_free(&L->plant); controller_free(&L->controller); sdof_free(&L->structure);
}

/* Reads the named part `name` of the spec with `read`. */
#define READ_PART(spec, name, read, dst) do { \
        PyObject *part_ = kio_field((spec), (name)); \
        if (part_ == NULL) return -1; \
        int rc_ = read(part_, (dst)); \
        Py_DECREF(part_); \
        if (rc_ < 0) return -1; \
    } while (0)

static int loop_read(PyObject *spec, Loop *L) {
    Py_ssize_t len;
    if (kio_long(spec, "steps", &L->steps) < 0 || kio_long(spec, "nde", &L->nde) < 0
        || kio_double(spec, "k0b", &L->k0b) < 0 || kio_double(spec, "initial_command", &L->initial_command) < 0
        || kio_doubles(spec, "noise_displacement", &L->noise_d, &L->n_noise, -1) < 0
        || kio_doubles(spec, "noise_acceleration", &L->noise_a, &len, L->n_noise) < 0)
        return -1;
    if (L->n_noise != 0 && L->n_noise < L->steps) {
        PyErr_SetString(PyExc_ValueError, "compiled loop spec: the noise must cover every step (or be empty)");
        return -1;
    }
    READ_PART(spec, "plant", plant_read, &L->plant);
    READ_PART(spec, "monitor", monitor_read, &L->monitor);
    READ_PART(spec, "controller", controller_read, &L->controller);
    if (L->nde) {
        READ_PART(spec, "structure", sdof_read, &L->structure);
        READ_PART(spec, "structure_fusion", fusion_read, &L->structure_fusion);
    }
    return 0;
}

/* Steps done: L->steps when the run finished inside the fast path, else the step that would leave it. */
static long loop_run(Loop *L, double *out) {
    const long n = L->steps;
    double *row[N_ROWS];
    for (int r = 0; r < N_ROWS; r++) row[r] = out + (size_t)r * (size_t)n;
    double command = L->initial_command, disturbance = 0.0, cmd_feedback = 0.0, cmd_sigma = 0.0;
    double ff_prev = 0.0, fb_prev = 0.0;
    for (long k = 0; k < n; k++) {
        /* ExperimentLoop._run_step: the answers are in (this loop answers every state) */
        if (!monitor_inputs_inside(&L->monitor, command, disturbance, cmd_feedback, cmd_sigma)) return k;
        PlantOutput o;
        if (plant_step(&L->plant, command, disturbance, L->n_noise ? L->noise_d[k] : 0.0,
                       L->n_noise ? L->noise_a[k] : 0.0, &o))
            return k;
        if (!monitor_outputs_inside(&L->monitor, o.displacement, o.acceleration)) return k;
        /* simulation.simulate: the record of the step */
        row[R_CMD][k] = command;
        row[R_FF][k] = ff_prev;
        row[R_FB][k] = fb_prev;
        row[R_UD][k] = disturbance;
        row[R_ACC][k] = o.acceleration;
        row[R_DISP][k] = o.displacement;
        double drift = o.drift, fk = o.restoring_force, force = 0.0;
        if (L->nde) {
            /* the structure node: Eq. 6 velocity, one SDOF step under the table's motion */
            double v0 = fusion_update(&L->structure_fusion, o.displacement, o.acceleration);
            SdofResponse s = sdof_step(&L->structure, o.displacement, v0);
            drift = s.drift;
            fk = s.restoring_force;
            force = s.force;
        }
        row[R_DRIFT][k] = drift;
        row[R_FK][k] = fk;
        row[R_FORCE][k] = force;
        if (k + 1 >= n) return n;          /* FINISHED: nothing more is answered */
        ControllerAnswer a = controller_update(&L->controller, k, o.acceleration);
        command = a.command;
        row[R_SIGMA][k] = a.nonlinear_signal;
        ff_prev = a.feedforward;
        fb_prev = a.feedback;
        cmd_feedback = a.feedback;
        cmd_sigma = a.nonlinear_signal;
        if (L->nde) disturbance = force / L->k0b;
    }
    return n;
}

/* ---- the module ------------------------------------------------------------------------------------------ */

static PyObject *run(PyObject *self, PyObject *args) {
    PyObject *spec, *out_obj;
    if (!PyArg_ParseTuple(args, "OO", &spec, &out_obj)) return NULL;
    Loop L;
    memset(&L, 0, sizeof(L));
    Py_buffer out;
    if (PyObject_GetBuffer(out_obj, &out, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return NULL;
    PyObject *result = NULL;
    if (loop_read(spec, &L) < 0) goto done;
    if (out.format == NULL || strcmp(out.format, "d") != 0 || out.itemsize != sizeof(double)
        || out.len != (Py_ssize_t)(sizeof(double) * N_ROWS * (size_t)L.steps)) {
        PyErr_Format(PyExc_ValueError, "compiled loop: out must be float64 of %d x %ld", N_ROWS, L.steps);
        goto done;
    }
    long done_steps;
    Py_BEGIN_ALLOW_THREADS
    done_steps = loop_run(&L, (double *)out.buf);
    Py_END_ALLOW_THREADS
    result = Py_BuildValue("(lll)", done_steps, L.plant.integrator.yielded,
                           L.nde ? L.structure.integrator.yielded : 0L);
done:
    loop_free(&L);
    PyBuffer_Release(&out);
    return result;
}

static PyMethodDef methods[] = {
    {"run", run, METH_VARARGS,
     "run(spec, out) -> (steps_done, plant_yielded_steps, structure_yielded_steps): the offline step loop "
     "(spec: a compiled.LoopSpec; out is float64, 10 x steps)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_offline_loop", "The offline simulation's step loop, compiled (see the C source).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__offline_loop(void) { return PyModule_Create(&module); }
