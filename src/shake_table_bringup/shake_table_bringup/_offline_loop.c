/* The offline simulation's step loop, compiled: shake_table_bringup.simulation's loop for the cases it covers.
 *
 * This is the same arithmetic as the Python cores, operation for operation and in the same order, so its numbers
 * are the Python loop's to the last bit (test_compiled_loop.py compares every array of many cases):
 *   table_plant.models.TablePlant.step (no carried structure), numerical_structure.integrator.HoldIntegrator.step,
 *   numerical_structure.springs.LinearSpring / ParallelElastoPlasticSpring, numerical_structure.sdof
 *   .SDOFStructure.step, numerical_structure.velocity.VelocityFusion.update, nsbc_controller.filters
 *   .DiscreteFilter.step, nsbc_controller.controller.SignalBasedController.update, and the lockstep path of
 *   table_plant.loop.ExperimentLoop with table_plant.safety.SafetyMonitor's fast path (every value inside its
 *   limit, no growth detector).
 *
 * It covers only a run in which nothing but that happens. At the first step that would leave it (a value beyond a
 * limit or not finite, the stroke), it stops and returns the step: the caller then runs the case through the
 * Python loop, which trips, ramps and reports exactly as the graph does. Built with -ffp-contract=off: a fused
 * multiply-add would round differently from Python's float arithmetic.
 *
 * run(spec, out) -> (steps_done, plant_yielded_steps, structure_yielded_steps); spec is the dict built by
 * shake_table_bringup.compiled, out a writable C-contiguous float64 buffer of 10 x steps (the rows of
 * compiled.ROWS).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---- reading the spec ------------------------------------------------------------------------------------ */

static int read_doubles(PyObject *seq, double **out, Py_ssize_t *len, const char *what) {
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
    if (len != NULL) *len = n;
    return 0;
}

static PyObject *item(PyObject *dict, const char *key) {
    PyObject *v = PyDict_GetItemString(dict, key);   /* borrowed */
    if (v == NULL) PyErr_Format(PyExc_KeyError, "compiled loop spec: %s missing", key);
    return v;
}

static int get_double(PyObject *dict, const char *key, double *out) {
    PyObject *v = item(dict, key);
    if (v == NULL) return -1;
    *out = PyFloat_AsDouble(v);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

static int get_long(PyObject *dict, const char *key, long *out) {
    PyObject *v = item(dict, key);
    if (v == NULL) return -1;
    *out = PyLong_AsLong(v);
    return (*out == -1 && PyErr_Occurred()) ? -1 : 0;
}

static int get_doubles(PyObject *dict, const char *key, double **out, Py_ssize_t *len) {
    PyObject *v = item(dict, key);
    return v == NULL ? -1 : read_doubles(v, out, len, key);
}

/* ---- springs (numerical_structure.springs) --------------------------------------------------------------- */

enum { SPRING_NONE = 0, SPRING_LINEAR = 1, SPRING_PARALLEL = 2 };

typedef struct {
    int kind;
    double k1, k_lin, delta, q;
    Py_ssize_t ne;
    double *w, *lim, *z;
} Spring;

static double spring_excess(const Spring *s) { return s->kind == SPRING_PARALLEL ? s->q : 0.0; }

static int spring_stays_elastic(const Spring *s, double delta) {
    if (s->kind != SPRING_PARALLEL) return 1;
    double inc = delta - s->delta;
    for (Py_ssize_t i = 0; i < s->ne; i++) {
        double zi = s->z[i] + inc;
        if (!(-s->lim[i] <= zi && zi <= s->lim[i])) return 0;
    }
    return 1;
}

static void spring_update(Spring *s, double delta) {
    if (s->kind != SPRING_PARALLEL) return;        /* linear: no state */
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

/* spring spec: (kind, k1, k_lin, weights, limits, z, delta, q) */
static int spring_read(PyObject *spec, Spring *s) {
    memset(s, 0, sizeof(*s));
    if (spec == Py_None) { s->kind = SPRING_NONE; return 0; }
    if (!PyTuple_Check(spec) || PyTuple_GET_SIZE(spec) != 8) {
        PyErr_SetString(PyExc_ValueError, "compiled loop spec: a spring is (kind, k1, k_lin, w, lim, z, delta, q)");
        return -1;
    }
    s->kind = (int)PyLong_AsLong(PyTuple_GET_ITEM(spec, 0));
    s->k1 = PyFloat_AsDouble(PyTuple_GET_ITEM(spec, 1));
    s->k_lin = PyFloat_AsDouble(PyTuple_GET_ITEM(spec, 2));
    Py_ssize_t nw, nl, nz;
    if (read_doubles(PyTuple_GET_ITEM(spec, 3), &s->w, &nw, "spring weights") < 0) return -1;
    if (read_doubles(PyTuple_GET_ITEM(spec, 4), &s->lim, &nl, "spring limits") < 0) return -1;
    if (read_doubles(PyTuple_GET_ITEM(spec, 5), &s->z, &nz, "spring z") < 0) return -1;
    s->delta = PyFloat_AsDouble(PyTuple_GET_ITEM(spec, 6));
    s->q = PyFloat_AsDouble(PyTuple_GET_ITEM(spec, 7));
    if (PyErr_Occurred()) return -1;
    if (nw != nl || nw != nz) {
        PyErr_SetString(PyExc_ValueError, "compiled loop spec: spring weights, limits and z differ in length");
        return -1;
    }
    s->ne = nw;
    return 0;
}

static void spring_free(Spring *s) { free(s->w); free(s->lim); free(s->z); }

/* ---- the hold integrator (numerical_structure.integrator.HoldIntegrator) --------------------------------- */

typedef struct {
    Py_ssize_t n, m, N;
    double *full;      /* n x (n + m + 1) */
    double *dheld;     /* n + m + 1 */
    double *c, *d;     /* n, m */
    double *drows;     /* N x (n + 2m) */
    double *hdesc;     /* N */
    double *erows;     /* n x (n + 2m + N) */
    double *x;         /* n */
    double *v, *w, *qs, *xn;   /* work */
    long yielded;
    Spring spring;
} Integrator;

/* integrator spec: (n, m, N, full, dheld, c, d, drows, hdesc, erows, x, yielded, spring) */
static int integrator_read(PyObject *spec, Integrator *g) {
    memset(g, 0, sizeof(*g));
    if (!PyTuple_Check(spec) || PyTuple_GET_SIZE(spec) != 13) {
        PyErr_SetString(PyExc_ValueError, "compiled loop spec: an integrator is a 13-tuple");
        return -1;
    }
    g->n = PyLong_AsSsize_t(PyTuple_GET_ITEM(spec, 0));
    g->m = PyLong_AsSsize_t(PyTuple_GET_ITEM(spec, 1));
    g->N = PyLong_AsSsize_t(PyTuple_GET_ITEM(spec, 2));
    if (PyErr_Occurred()) return -1;
    Py_ssize_t n = g->n, m = g->m, N = g->N, len;
    struct { int index; double **dst; Py_ssize_t size; const char *what; } parts[] = {
        {3, &g->full, n * (n + m + 1), "full rows"}, {4, &g->dheld, n + m + 1, "held drift row"},
        {5, &g->c, n, "c_delta"}, {6, &g->d, m, "d_delta"}, {7, &g->drows, N * (n + 2 * m), "sub-step drift rows"},
        {8, &g->hdesc, N, "impulse response"}, {9, &g->erows, n * (n + 2 * m + N), "end rows"}, {10, &g->x, n, "x"},
    };
    for (size_t i = 0; i < sizeof(parts) / sizeof(parts[0]); i++) {
        if (read_doubles(PyTuple_GET_ITEM(spec, parts[i].index), parts[i].dst, &len, parts[i].what) < 0) return -1;
        if (len != parts[i].size) {
            PyErr_Format(PyExc_ValueError, "compiled loop spec: integrator %s has %zd values, expected %zd",
                         parts[i].what, len, parts[i].size);
            return -1;
        }
    }
    g->yielded = PyLong_AsLong(PyTuple_GET_ITEM(spec, 11));
    if (PyErr_Occurred()) return -1;
    if (spring_read(PyTuple_GET_ITEM(spec, 12), &g->spring) < 0) return -1;
    g->v = (double *)calloc((size_t)(n + m + 1), sizeof(double));
    g->w = (double *)calloc((size_t)(n + 2 * m + N), sizeof(double));
    g->qs = (double *)calloc((size_t)(N + 1), sizeof(double));
    g->xn = (double *)calloc((size_t)n, sizeof(double));
    if (!g->v || !g->w || !g->qs || !g->xn) { PyErr_NoMemory(); return -1; }
    return 0;
}

static void integrator_free(Integrator *g) {
    free(g->full); free(g->dheld); free(g->c); free(g->d); free(g->drows); free(g->hdesc); free(g->erows);
    free(g->x); free(g->v); free(g->w); free(g->qs); free(g->xn);
    spring_free(&g->spring);
}

static double dot(const double *a, const double *b, Py_ssize_t n) {
    double s = 0.0;                 /* the cores' dot (numerical_structure.integrator.ordered_dot): one addition after another */
    for (Py_ssize_t i = 0; i < n; i++) s += a[i] * b[i];
    return s;
}

/* HoldIntegrator.step(u, u_start): u_start NULL holds u over the step; otherwise the inputs ramp. */
static const double *integrator_step(Integrator *g, const double *u, const double *u_start) {
    Py_ssize_t n = g->n, m = g->m, N = g->N, nv = n + m + 1;
    double *v = g->v;
    memcpy(v, g->x, sizeof(double) * (size_t)n);
    for (Py_ssize_t j = 0; j < m; j++) v[n + j] = u_start == NULL ? u[j] : 0.5 * (u_start[j] + u[j]);
    Spring *s = &g->spring;
    if (s->kind == SPRING_NONE) {
        v[n + m] = 0.0;
        for (Py_ssize_t i = 0; i < n; i++) g->xn[i] = dot(g->full + i * nv, v, nv);
        memcpy(g->x, g->xn, sizeof(double) * (size_t)n);
        return g->x;
    }
    double q = spring_excess(s);
    v[n + m] = q;
    for (Py_ssize_t i = 0; i < n; i++) g->xn[i] = dot(g->full + i * nv, v, nv);
    double delta = u_start == NULL ? dot(g->dheld, v, nv) : dot(g->c, g->xn, n) + dot(g->d, u, m);
    if (spring_stays_elastic(s, delta)) {
        spring_update(s, delta);
        memcpy(g->x, g->xn, sizeof(double) * (size_t)n);
        return g->x;
    }
    g->yielded += 1;
    Py_ssize_t nw = n + 2 * m;
    double *w = g->w, *qs = g->qs;
    memcpy(w, g->x, sizeof(double) * (size_t)n);
    for (Py_ssize_t j = 0; j < m; j++) {
        w[n + j] = u_start == NULL ? u[j] : u_start[j];
        w[n + m + j] = u[j];
    }
    Py_ssize_t last = N - 1;
    qs[0] = q;
    for (Py_ssize_t i = 0; i < N; i++) {
        double free_part = dot(g->drows + i * nw, w, nw);
        double forced = dot(g->hdesc + (last - i), qs, i + 1);
        spring_update(s, free_part + forced);
        qs[i + 1] = spring_excess(s);
    }
    memcpy(w + nw, qs, sizeof(double) * (size_t)N);
    Py_ssize_t ne = nw + N;
    for (Py_ssize_t i = 0; i < n; i++) g->xn[i] = dot(g->erows + i * ne, w, ne);
    memcpy(g->x, g->xn, sizeof(double) * (size_t)n);
    return g->x;
}

/* ---- filters (nsbc_controller.filters.DiscreteFilter) and the velocity fusion (Eq. 6) ---------------------- */

typedef struct {
    int present;
    Py_ssize_t n;      /* coefficients; the state has n - 1 */
    double *b, *a, *z;
} Filter;

/* filter spec: None or (b, a, z) */
static int filter_read(PyObject *spec, Filter *f) {
    memset(f, 0, sizeof(*f));
    if (spec == Py_None) return 0;
    if (!PyTuple_Check(spec) || PyTuple_GET_SIZE(spec) != 3) {
        PyErr_SetString(PyExc_ValueError, "compiled loop spec: a filter is (b, a, z)");
        return -1;
    }
    Py_ssize_t nb, na, nz;
    if (read_doubles(PyTuple_GET_ITEM(spec, 0), &f->b, &nb, "filter b") < 0) return -1;
    if (read_doubles(PyTuple_GET_ITEM(spec, 1), &f->a, &na, "filter a") < 0) return -1;
    if (read_doubles(PyTuple_GET_ITEM(spec, 2), &f->z, &nz, "filter z") < 0) return -1;
    if (nb != na || nz != nb - 1) {
        PyErr_SetString(PyExc_ValueError, "compiled loop spec: filter b, a, z lengths do not match");
        return -1;
    }
    f->n = nb;
    f->present = 1;
    return 0;
}

static void filter_free(Filter *f) { free(f->b); free(f->a); free(f->z); }

static double filter_step(Filter *f, double x) {
    double *z = f->z;
    const double *b = f->b, *a = f->a;
    Py_ssize_t n = f->n - 1;
    double y = b[0] * x + (n ? z[0] : 0.0);
    for (Py_ssize_t i = 0; i < n - 1; i++) z[i] = z[i + 1] + b[i + 1] * x - a[i + 1] * y;
    if (n) z[n - 1] = b[n] * x - a[n] * y;
    return y;
}

typedef struct { double alpha, gain_d, gain_a, v, y_prev; } Fusion;

/* fusion spec: (alpha, gain_d, gain_a, v, y_prev) */
static int fusion_read(PyObject *spec, Fusion *f) {
    double *vals; Py_ssize_t n;
    if (read_doubles(spec, &vals, &n, "velocity fusion") < 0) return -1;
    if (n != 5) { free(vals); PyErr_SetString(PyExc_ValueError, "compiled loop spec: fusion has 5 values"); return -1; }
    f->alpha = vals[0]; f->gain_d = vals[1]; f->gain_a = vals[2]; f->v = vals[3]; f->y_prev = vals[4];
    free(vals);
    return 0;
}

static double fusion_update(Fusion *f, double y, double a) {
    f->v = f->alpha * f->v + f->gain_d * (y - f->y_prev) + f->gain_a * a;
    f->y_prev = y;
    return f->v;
}

/* ---- the loop -------------------------------------------------------------------------------------------- */

enum { R_ACC, R_DISP, R_CMD, R_FF, R_FB, R_UD, R_DRIFT, R_FK, R_SIGMA, R_FORCE, N_ROWS };

typedef struct {
    long steps, nde, plant_structure;
    double dt, stroke, f_max, f_vel, s_c1, k0b, initial_command, last_command;
    double structure_start[2];      /* SDOFStructure's table displacement and velocity of the step before */
    double *in_bounds, *out_bounds, *line, *applied, *ff, *ref, *noise_d, *noise_a;
    Py_ssize_t n_line, n_applied, n_ff, n_ref, n_noise;
    Integrator plant, structure;
    Filter model, k_sigma, k_e;
    Fusion monitor_fusion, structure_fusion;
} Loop;

static void loop_free(Loop *L) {
    free(L->in_bounds); free(L->out_bounds); free(L->line); free(L->applied); free(L->ff); free(L->ref);
    free(L->noise_d); free(L->noise_a);
    integrator_free(&L->plant); integrator_free(&L->structure);
    filter_free(&L->model); filter_free(&L->k_sigma); filter_free(&L->k_e);
}

static int loop_read(PyObject *spec, Loop *L) {
    Py_ssize_t len;
    PyObject *v;
    if (get_long(spec, "steps", &L->steps) < 0 || get_long(spec, "nde", &L->nde) < 0
        || get_long(spec, "plant_structure", &L->plant_structure) < 0 || get_double(spec, "dt", &L->dt) < 0
        || get_double(spec, "stroke", &L->stroke) < 0 || get_double(spec, "friction", &L->f_max) < 0
        || get_double(spec, "friction_velocity", &L->f_vel) < 0
        || get_double(spec, "structure_c1", &L->s_c1) < 0 || get_double(spec, "k0b", &L->k0b) < 0
        || get_double(spec, "initial_command", &L->initial_command) < 0
        || get_double(spec, "last_command", &L->last_command) < 0)
        return -1;
    if (get_doubles(spec, "in_bounds", &L->in_bounds, &len) < 0) return -1;
    if (len != 5) { PyErr_SetString(PyExc_ValueError, "compiled loop spec: in_bounds has 5 values"); return -1; }
    if (get_doubles(spec, "out_bounds", &L->out_bounds, &len) < 0) return -1;
    if (len != 3) { PyErr_SetString(PyExc_ValueError, "compiled loop spec: out_bounds has 3 values"); return -1; }
    if (get_doubles(spec, "delay_line", &L->line, &L->n_line) < 0) return -1;
    if (get_doubles(spec, "applied", &L->applied, &L->n_applied) < 0) return -1;
    if (L->n_applied < 1) { PyErr_SetString(PyExc_ValueError, "compiled loop spec: applied is empty"); return -1; }
    if (get_doubles(spec, "feedforward", &L->ff, &L->n_ff) < 0) return -1;
    if (get_doubles(spec, "reference", &L->ref, &L->n_ref) < 0) return -1;
    if (get_doubles(spec, "noise_displacement", &L->noise_d, &L->n_noise) < 0) return -1;
    if (get_doubles(spec, "noise_acceleration", &L->noise_a, &len) < 0) return -1;
    if (len != L->n_noise || (L->n_noise != 0 && L->n_noise < L->steps)) {
        PyErr_SetString(PyExc_ValueError, "compiled loop spec: the noise must cover every step (or be empty)");
        return -1;
    }
    if ((v = item(spec, "plant")) == NULL || integrator_read(v, &L->plant) < 0) return -1;
    if ((v = item(spec, "structure")) == NULL) return -1;
    if (v != Py_None && integrator_read(v, &L->structure) < 0) return -1;
    if (L->nde && v == Py_None) { PyErr_SetString(PyExc_ValueError, "compiled loop spec: NDE without a structure"); return -1; }
    if (L->nde) {
        double *start;
        if (get_doubles(spec, "structure_start", &start, &len) < 0) return -1;
        if (len != 2) { free(start); PyErr_SetString(PyExc_ValueError, "compiled loop spec: structure_start"); return -1; }
        L->structure_start[0] = start[0];
        L->structure_start[1] = start[1];
        free(start);
    }
    if ((v = item(spec, "model")) == NULL || filter_read(v, &L->model) < 0) return -1;
    if (!L->model.present) { PyErr_SetString(PyExc_ValueError, "compiled loop spec: no model filter"); return -1; }
    if ((v = item(spec, "k_sigma")) == NULL || filter_read(v, &L->k_sigma) < 0) return -1;
    if ((v = item(spec, "k_e")) == NULL || filter_read(v, &L->k_e) < 0) return -1;
    if ((v = item(spec, "monitor_fusion")) == NULL || fusion_read(v, &L->monitor_fusion) < 0) return -1;
    if ((v = item(spec, "structure_fusion")) == NULL || fusion_read(v, &L->structure_fusion) < 0) return -1;
    if (L->plant.m != 2 || (L->nde && L->structure.m != 2)) {
        PyErr_SetString(PyExc_ValueError, "compiled loop spec: the plant and the structure take two inputs");
        return -1;
    }
    if (L->plant_structure && L->plant.n < 4) {
        PyErr_SetString(PyExc_ValueError, "compiled loop spec: a mounted SDOF needs states y0, v0, y1, v1");
        return -1;
    }
    return 0;
}

/* Steps done: L->steps when the run finished inside the fast path, else the step that would leave it. */
static long loop_run(Loop *L, double *out) {
    const long n = L->steps;
    double *row[N_ROWS];
    for (int r = 0; r < N_ROWS; r++) row[r] = out + (size_t)r * (size_t)n;
    const double dt = L->dt;
    const double *ib = L->in_bounds, *ob = L->out_bounds;
    double command = L->initial_command, disturbance = 0.0, cmd_feedback = 0.0, cmd_sigma = 0.0;
    double ff_prev = 0.0, fb_prev = 0.0, last_command = L->last_command;
    Py_ssize_t line_head = 0, applied_head = 0;
    for (long k = 0; k < n; k++) {
        /* ExperimentLoop._run_step: the answers are in (this loop answers every state); SafetyMonitor.check_inputs */
        double rate = (command - last_command) / dt;
        if (!(fabs(command) <= ib[0] && fabs(rate) <= ib[1] && fabs(disturbance) <= ib[2]
              && fabs(cmd_feedback) <= ib[3] && fabs(cmd_sigma) <= ib[4]))
            return k;
        last_command = command;
        /* TablePlant.step */
        double w = command + disturbance;
        if (L->n_line) {
            double oldest = L->line[line_head];
            L->line[line_head] = w;
            line_head = (line_head + 1) % L->n_line;
            w = oldest;
        }
        const double v_start = L->plant.x[1];
        double friction = L->f_max != 0.0 ? -L->f_max * tanh(v_start / L->f_vel) : 0.0;
        double u[2] = {w, friction + 0.0};
        const double *x = integrator_step(&L->plant, u, NULL);
        double y0 = x[0];
        double acc = (x[1] - v_start) / dt;
        if (!(-L->stroke <= y0 && y0 <= L->stroke)) return k;
        double drift = 0.0, fk = 0.0;
        if (L->plant_structure) {
            drift = x[2] - y0;
            fk = L->plant.spring.k1 * drift + spring_excess(&L->plant.spring);
        }
        double disp_m = y0, acc_m = acc;
        if (L->n_noise) { disp_m = y0 + L->noise_d[k]; acc_m = acc + L->noise_a[k]; }
        /* SafetyMonitor.check_outputs */
        if (!(isfinite(disp_m) && isfinite(acc_m))) return k;
        double velocity = fusion_update(&L->monitor_fusion, disp_m, acc_m);
        if (!(fabs(disp_m) <= ob[0] && fabs(velocity) <= ob[1] && fabs(acc_m) <= ob[2])) return k;
        /* simulation.simulate: the record of the step */
        row[R_CMD][k] = command;
        row[R_FF][k] = ff_prev;
        row[R_FB][k] = fb_prev;
        row[R_UD][k] = disturbance;
        row[R_ACC][k] = acc_m;
        row[R_DISP][k] = disp_m;
        double force = 0.0;
        if (L->nde) {
            /* VelocityFusion.update, SDOFStructure.step */
            double v0 = fusion_update(&L->structure_fusion, disp_m, acc_m);
            Integrator *g = &L->structure;
            double table[2] = {disp_m, v0};
            const double *xs = integrator_step(g, table, L->structure_start);
            drift = xs[0] - disp_m;
            fk = g->spring.k1 * drift + spring_excess(&g->spring);
            force = L->s_c1 * (xs[1] - v0) + fk;
            L->structure_start[0] = disp_m;
            L->structure_start[1] = v0;
        }
        row[R_DRIFT][k] = drift;
        row[R_FK][k] = fk;
        row[R_FORCE][k] = force;
        if (k + 1 >= n) return n;          /* FINISHED: nothing more is answered */
        /* SignalBasedController.update */
        double model_acc = filter_step(&L->model, L->applied[applied_head]);
        double sigma = acc_m - model_acc;
        double ref = k < L->n_ref ? L->ref[k] : 0.0;
        double feedback = L->k_sigma.present ? filter_step(&L->k_sigma, sigma) : 0.0;
        if (L->k_e.present) feedback += filter_step(&L->k_e, ref - acc_m);
        long target = k + 1;
        double ff = target < L->n_ff ? L->ff[target] : 0.0;
        command = ff + feedback;
        L->applied[applied_head] = command;
        applied_head = (applied_head + 1) % L->n_applied;
        row[R_SIGMA][k] = sigma;
        ff_prev = ff;
        fb_prev = feedback;
        cmd_feedback = feedback;
        cmd_sigma = sigma;
        if (L->nde) disturbance = force / L->k0b;
    }
    return n;
}

/* ---- the module ------------------------------------------------------------------------------------------ */

static PyObject *run(PyObject *self, PyObject *args) {
    PyObject *spec, *out_obj;
    if (!PyArg_ParseTuple(args, "O!O", &PyDict_Type, &spec, &out_obj)) return NULL;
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
    result = Py_BuildValue("(lll)", done_steps, L.plant.yielded, L.nde ? L.structure.yielded : 0L);
done:
    loop_free(&L);
    PyBuffer_Release(&out);
    return result;
}

static PyMethodDef methods[] = {
    {"run", run, METH_VARARGS,
     "run(spec, out) -> (steps_done, plant_yielded_steps, structure_yielded_steps): the offline step loop "
     "(shake_table_bringup.compiled builds spec; out is float64, 10 x steps)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_offline_loop", "The offline simulation's step loop, compiled (see the C source).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__offline_loop(void) { return PyModule_Create(&module); }
