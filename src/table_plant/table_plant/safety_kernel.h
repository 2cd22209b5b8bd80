/* The compiled fast path of table_plant.safety.SafetyMonitor: a step whose every value is inside its limit (and
 * finite), without a growth detector. Anything else leaves the fast path: the caller runs the step through the
 * Python monitor, which counts, trips and reports. State: safety.MonitorKernelState. */
#ifndef TABLE_PLANT_SAFETY_KERNEL_H
#define TABLE_PLANT_SAFETY_KERNEL_H

#include "numerical_structure/velocity_kernel.h"       /* first: Python.h before any system header */

#include <math.h>

typedef struct {
    double dt;
    double command_bound, command_rate_bound, disturbance_bound, feedback_bound, nonlinear_signal_bound;
    double displacement_bound, velocity_bound, acceleration_bound;
    double last_command, velocity;
    Fusion fusion;
} Monitor;

static inline int monitor_read(PyObject *state, Monitor *m) {
    memset(m, 0, sizeof(*m));
    if (kio_double(state, "dt", &m->dt) < 0 || kio_double(state, "command_bound", &m->command_bound) < 0
        || kio_double(state, "command_rate_bound", &m->command_rate_bound) < 0
        || kio_double(state, "disturbance_bound", &m->disturbance_bound) < 0
        || kio_double(state, "feedback_bound", &m->feedback_bound) < 0
        || kio_double(state, "nonlinear_signal_bound", &m->nonlinear_signal_bound) < 0
        || kio_double(state, "displacement_bound", &m->displacement_bound) < 0
        || kio_double(state, "velocity_bound", &m->velocity_bound) < 0
        || kio_double(state, "acceleration_bound", &m->acceleration_bound) < 0
        || kio_double(state, "last_command", &m->last_command) < 0 || kio_double(state, "velocity", &m->velocity) < 0)
        return -1;
    PyObject *f = kio_field(state, "fusion");
    if (f == NULL) return -1;
    int rc = fusion_read(f, &m->fusion);
    Py_DECREF(f);
    return rc;
}

/* SafetyMonitor.check_inputs on its fast path: 1 (inside: the command counts as applied), 0 (leaves it; the
 * state is untouched). */
static inline int monitor_inputs_inside(Monitor *m, double command, double disturbance, double feedback, double sigma) {
    double rate = (command - m->last_command) / m->dt;
    if (!(fabs(command) <= m->command_bound && fabs(rate) <= m->command_rate_bound
          && fabs(disturbance) <= m->disturbance_bound && fabs(feedback) <= m->feedback_bound
          && fabs(sigma) <= m->nonlinear_signal_bound))
        return 0;
    m->last_command = command;
    return 1;
}

/* SafetyMonitor.check_outputs on its fast path: 1 (inside), 0 (leaves it: a value not finite, the fusion not
 * updated; or beyond a limit). */
static inline int monitor_outputs_inside(Monitor *m, double displacement, double acceleration) {
    if (!(isfinite(displacement) && isfinite(acceleration))) return 0;
    double velocity = m->velocity = fusion_update(&m->fusion, displacement, acceleration);
    return fabs(displacement) <= m->displacement_bound && fabs(velocity) <= m->velocity_bound
           && fabs(acceleration) <= m->acceleration_bound;
}

static inline PyObject *monitor_export(const Monitor *m) {
    PyObject *d = PyDict_New();
    if (d == NULL) return NULL;
    if (kio_put_double(d, "dt", m->dt) < 0 || kio_put_double(d, "command_bound", m->command_bound) < 0
        || kio_put_double(d, "command_rate_bound", m->command_rate_bound) < 0
        || kio_put_double(d, "disturbance_bound", m->disturbance_bound) < 0
        || kio_put_double(d, "feedback_bound", m->feedback_bound) < 0
        || kio_put_double(d, "nonlinear_signal_bound", m->nonlinear_signal_bound) < 0
        || kio_put_double(d, "displacement_bound", m->displacement_bound) < 0
        || kio_put_double(d, "velocity_bound", m->velocity_bound) < 0
        || kio_put_double(d, "acceleration_bound", m->acceleration_bound) < 0
        || kio_put_double(d, "last_command", m->last_command) < 0 || kio_put_double(d, "velocity", m->velocity) < 0
        || kio_put(d, "fusion", fusion_export(&m->fusion)) < 0) {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}

#endif
