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
 * A controller of the contract (nsbc_controller.contract, a user's file or entry point) is driven here too: its own
 * update(step, state) is called each step, with the GIL held, on a TableStateView made as ContractController.update
 * makes it, and its answer is checked as contract.parse_answer checks it (a float, or a dict of str to floats with
 * "command"). An answer of any other form, one not finite, or an exception leaves the fast path at that step, and
 * the case is run again in Python with a new controller, which reports it as the graph does.
 *
 * run(spec, out) -> (steps_done, plant_yielded_steps, structure_yielded_steps, update_seconds); spec is a
 * compiled.LoopSpec, out a writable C-contiguous float64 buffer of 10 x steps (the rows of compiled.ROWS);
 * update_seconds is the time a contract controller's own update calls took (0 for a built-in).
 */
#include "table_plant/models_kernel.h"
#include "table_plant/safety_kernel.h"
#include "numerical_structure/sdof_kernel.h"
#include "numerical_structure/velocity_kernel.h"
#include "nsbc_controller/controller_kernel.h"

#include <structmember.h>   /* T_OBJECT_EX: a __slots__ member */
#include <time.h>          /* after Python.h (in the kernels' headers), which sets the POSIX level */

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
    PyObject *contract_update;     /* a contract controller's update(step, state), or NULL: the built-in above */
    PyObject *state_type;          /* contract.TableStateView */
    Py_ssize_t state_slot[5];      /* where its __slots__ step, displacement, acceleration, command, disturbance are */
    PyObject *key_command, *key_feedforward, *key_feedback, *key_sigma;
    double update_seconds;
} Loop;

static void loop_free(Loop *L) {
    free(L->noise_d); free(L->noise_a);
    plant_free(&L->plant); controller_free(&L->controller); sdof_free(&L->structure);
    Py_XDECREF(L->contract_update); Py_XDECREF(L->state_type);
    Py_XDECREF(L->key_command); Py_XDECREF(L->key_feedforward); Py_XDECREF(L->key_feedback); Py_XDECREF(L->key_sigma);
}

/* The offsets of TableStateView's five __slots__ (its __init__ only stores its arguments there, in this order):
 * a state is then made as its type allocates it and filled in place, without a Python call. */
static int state_slots(Loop *L) {
    static const char *names[5] = {"step", "displacement", "acceleration", "command", "disturbance"};
    if (!PyType_Check(L->state_type)) {
        PyErr_SetString(PyExc_TypeError, "compiled loop spec: state_type must be a type");
        return -1;
    }
    for (int i = 0; i < 5; i++) {
        PyObject *d = PyDict_GetItemString(((PyTypeObject *)L->state_type)->tp_dict, names[i]);   /* borrowed */
        if (d == NULL || !PyObject_TypeCheck(d, &PyMemberDescr_Type)
            || ((PyMemberDescrObject *)d)->d_member->type != T_OBJECT_EX) {
            PyErr_Format(PyExc_TypeError, "compiled loop spec: state_type has no slot %s", names[i]);
            return -1;
        }
        L->state_slot[i] = ((PyMemberDescrObject *)d)->d_member->offset;
    }
    return 0;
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
    PyObject *update = kio_field(spec, "contract_update");
    if (update == NULL) return -1;
    if (update == Py_None) {
        Py_DECREF(update);
        READ_PART(spec, "controller", controller_read, &L->controller);
    } else {
        L->contract_update = update;
        if ((L->state_type = kio_field(spec, "state_type")) == NULL || state_slots(L) < 0) return -1;
        if ((L->key_command = PyUnicode_InternFromString("command")) == NULL
            || (L->key_feedforward = PyUnicode_InternFromString("feedforward")) == NULL
            || (L->key_feedback = PyUnicode_InternFromString("feedback")) == NULL
            || (L->key_sigma = PyUnicode_InternFromString("nonlinear_signal")) == NULL)
            return -1;
    }
    if (L->nde) {
        READ_PART(spec, "structure", sdof_read, &L->structure);
        READ_PART(spec, "structure_fusion", fusion_read, &L->structure_fusion);
    }
    return 0;
}

static double now_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* A number of an answer as contract._number takes it (a float, a float subclass such as numpy.float64, or an int
 * that is not a bool), finite: 1; anything else: 0 (the Python loop then says what it is). */
static int answer_number(PyObject *v, double *out) {
    if (PyFloat_Check(v)) *out = PyFloat_AS_DOUBLE(v);
    else if (PyLong_CheckExact(v)) {
        *out = PyLong_AsDouble(v);
        if (*out == -1.0 && PyErr_Occurred()) { PyErr_Clear(); return 0; }
    } else return 0;
    return isfinite(*out);
}

/* ContractController.update and contract.parse_answer for one step, on the fast path: 1 with the answer in `a`,
 * 0 when it leaves it (an exception, an answer of another form, a value not finite), -1 with the error set for
 * what is not the controller's failure but the process's (KeyboardInterrupt, SystemExit: not an Exception, which
 * ContractController.update does not catch either). Needs the GIL. */
static int contract_update(Loop *L, long k, double acceleration, double displacement, double command,
                           double disturbance, ControllerAnswer *a) {
    PyObject *step = PyLong_FromLong(k);
    if (step == NULL) { PyErr_Clear(); return 0; }
    PyObject *args[5] = {step, PyFloat_FromDouble(displacement), PyFloat_FromDouble(acceleration),
                         PyFloat_FromDouble(command), PyFloat_FromDouble(disturbance)};
    PyObject *state = NULL, *answer = NULL;
    int ok = 0;
    if (args[1] == NULL || args[2] == NULL || args[3] == NULL || args[4] == NULL) goto done;
    PyTypeObject *type = (PyTypeObject *)L->state_type;
    state = type->tp_alloc(type, 0);
    if (state == NULL) goto done;
    for (int i = 0; i < 5; i++) {                 /* TableStateView.__init__: each argument into its slot */
        Py_INCREF(args[i]);
        *(PyObject **)((char *)state + L->state_slot[i]) = args[i];
    }
    PyObject *call[2] = {step, state};
    double t0 = now_s();
    answer = PyObject_Vectorcall(L->contract_update, call, 2, NULL);
    L->update_seconds += now_s() - t0;
    if (answer == NULL) goto done;
    double cmd, ff, fb = 0.0, sigma = 0.0;
    if (PyDict_CheckExact(answer)) {
        PyObject *key, *value;
        Py_ssize_t pos = 0;
        double v;
        while (PyDict_Next(answer, &pos, &key, &value))       /* every value a finite number, every key a str */
            if (!PyUnicode_CheckExact(key) || !answer_number(value, &v)) goto done;
        PyObject *c = PyDict_GetItemWithError(answer, L->key_command);
        if (c == NULL || !answer_number(c, &cmd)) goto done;
        PyObject *f = PyDict_GetItemWithError(answer, L->key_feedback);
        if (f != NULL && !answer_number(f, &fb)) goto done;
        PyObject *p = PyDict_GetItemWithError(answer, L->key_feedforward);
        if (p != NULL) { if (!answer_number(p, &ff)) goto done; }
        else ff = cmd - fb;                     /* what is not feedback (contract._parse) */
        PyObject *s = PyDict_GetItemWithError(answer, L->key_sigma);
        if (s != NULL && !answer_number(s, &sigma)) goto done;
    } else if (answer_number(answer, &cmd)) {
        ff = cmd;
    } else goto done;
    a->command = cmd;
    a->feedforward = ff;
    a->feedback = fb;
    a->nonlinear_signal = sigma;
    ok = 1;
done:
    if (!ok && PyErr_Occurred()) {
        if (PyErr_ExceptionMatches(PyExc_Exception)) PyErr_Clear();
        else ok = -1;                                  /* Ctrl-C in the controller's code: the caller's */
    }
    Py_XDECREF(answer); Py_XDECREF(state);
    for (int i = 0; i < 5; i++) Py_XDECREF(args[i]);
    return ok;
}

/* Steps done: L->steps when the run finished inside the fast path, else the step that would leave it; -1 with the
 * error set when a contract controller's call raised what is not an Exception (KeyboardInterrupt). */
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
        ControllerAnswer a;
        if (L->contract_update == NULL) a = controller_update(&L->controller, k, o.acceleration);
        else {
            int ok = contract_update(L, k, o.acceleration, o.displacement, command, disturbance, &a);
            if (ok < 0) return -1;          /* the error is set */
            if (!ok) return k;
        }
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
    if (L.contract_update != NULL) {           /* it calls the controller's Python each step: the GIL held */
        done_steps = loop_run(&L, (double *)out.buf);
    } else {
        Py_BEGIN_ALLOW_THREADS
        done_steps = loop_run(&L, (double *)out.buf);
        Py_END_ALLOW_THREADS
    }
    if (done_steps < 0) goto done;
    result = Py_BuildValue("(llld)", done_steps, L.plant.integrator.yielded,
                           L.nde ? L.structure.integrator.yielded : 0L, L.update_seconds);
done:
    loop_free(&L);
    PyBuffer_Release(&out);
    return result;
}

static PyMethodDef methods[] = {
    {"run", run, METH_VARARGS,
     "run(spec, out) -> (steps_done, plant_yielded_steps, structure_yielded_steps, update_seconds): the offline "
     "step loop (spec: a compiled.LoopSpec; out is float64, 10 x steps)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_offline_loop", "The offline simulation's step loop, compiled (see the C source).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__offline_loop(void) { return PyModule_Create(&module); }
