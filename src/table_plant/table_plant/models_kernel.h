/* The compiled step of table_plant.models.TablePlant for a bare table or one carrying the paper's SDOF in its
 * state space (not a carried Structure of its own). State: models.TablePlantKernelState; the measurement noise of
 * the run comes drawn beforehand (TablePlant.kernel_noise), one value per step. */
#ifndef TABLE_PLANT_MODELS_KERNEL_H
#define TABLE_PLANT_MODELS_KERNEL_H

#include "numerical_structure/integrator_kernel.h"       /* first: Python.h before any system header */

#include <math.h>

typedef struct {
    Integrator integrator;
    int carries_sdof;
    double *line;                  /* the delay line, a ring: line[head] is the oldest */
    Py_ssize_t n_line, head;
    double friction, friction_velocity, stroke, dt;
    long step_index;
} Plant;

typedef struct { double displacement, acceleration, drift, restoring_force; } PlantOutput;

static inline void plant_free(Plant *p) { integrator_free(&p->integrator); free(p->line); memset(p, 0, sizeof(*p)); }

static inline int plant_read(PyObject *state, Plant *p) {
    memset(p, 0, sizeof(*p));
    long carries;
    if (kio_long(state, "carries_sdof", &carries) < 0 || kio_double(state, "friction", &p->friction) < 0
        || kio_double(state, "friction_velocity", &p->friction_velocity) < 0
        || kio_double(state, "stroke", &p->stroke) < 0 || kio_double(state, "dt", &p->dt) < 0
        || kio_long(state, "step_index", &p->step_index) < 0
        || kio_doubles(state, "delay_line", &p->line, &p->n_line, -1) < 0)
        return -1;
    p->carries_sdof = (int)carries;
    PyObject *g = kio_field(state, "integrator");
    if (g == NULL) { plant_free(p); return -1; }
    int rc = integrator_read(g, &p->integrator);
    Py_DECREF(g);
    if (rc < 0) { plant_free(p); return -1; }
    if (p->integrator.m != 2 || p->integrator.n < (p->carries_sdof ? 4 : 2)) {
        plant_free(p);
        PyErr_SetString(PyExc_ValueError, "kernel state: a table takes (w, force) and has states y0, v0 (y1, v1)");
        return -1;
    }
    return 0;
}

/* TablePlant.step(command, disturbance) with the step's noise; 0, or 1 when the step ends beyond the stroke
 * (StrokeLimitError: *out is then not set). */
static inline int plant_step(Plant *p, double command, double disturbance, double noise_d, double noise_a,
                      PlantOutput *out) {
    double w = command + disturbance;
    if (p->n_line) {
        double oldest = p->line[p->head];
        p->line[p->head] = w;
        p->head = (p->head + 1) % p->n_line;
        w = oldest;
    }
    Integrator *g = &p->integrator;
    const double v_start = g->x[1];
    double friction = p->friction != 0.0 ? -p->friction * tanh(v_start / p->friction_velocity) : 0.0;
    double u[2] = {w, friction + 0.0};
    const double *x = integrator_step(g, u, NULL);
    double y0 = x[0];
    double acc = (x[1] - v_start) / p->dt;
    p->step_index += 1;
    if (!(-p->stroke <= y0 && y0 <= p->stroke)) return 1;
    out->drift = out->restoring_force = 0.0;
    if (p->carries_sdof) {
        out->drift = x[2] - y0;
        out->restoring_force = g->spring.k1 * out->drift + spring_excess(&g->spring);
    }
    out->displacement = y0 + noise_d;
    out->acceleration = acc + noise_a;
    return 0;
}

static inline PyObject *plant_export(const Plant *p) {
    PyObject *d = PyDict_New();
    if (d == NULL) return NULL;
    if (kio_put(d, "integrator", integrator_export(&p->integrator)) < 0
        || kio_put(d, "carries_sdof", PyBool_FromLong(p->carries_sdof)) < 0
        || kio_put(d, "delay_line", kio_ring(p->line, p->n_line, p->head)) < 0
        || kio_put_double(d, "friction", p->friction) < 0
        || kio_put_double(d, "friction_velocity", p->friction_velocity) < 0
        || kio_put_double(d, "stroke", p->stroke) < 0 || kio_put_double(d, "dt", p->dt) < 0
        || kio_put_long(d, "step_index", p->step_index) < 0) {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}

#endif
