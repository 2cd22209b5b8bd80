/* The compiled step of numerical_structure.integrator.HoldIntegrator: the same arithmetic as the Python step,
 * operation for operation, every dot product added in order from 0.0 (integrator.ordered_dot, whose bits the
 * Python `dot` has on every interpreter). State: integrator.HoldIntegratorKernelState. */
#ifndef NUMERICAL_STRUCTURE_INTEGRATOR_KERNEL_H
#define NUMERICAL_STRUCTURE_INTEGRATOR_KERNEL_H

#include "numerical_structure/springs_kernel.h"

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

static inline double ordered_dot(const double *a, const double *b, Py_ssize_t n) {
    double s = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) s += a[i] * b[i];
    return s;
}

static inline void integrator_free(Integrator *g) {
    free(g->full); free(g->dheld); free(g->c); free(g->d); free(g->drows); free(g->hdesc); free(g->erows);
    free(g->x); free(g->v); free(g->w); free(g->qs); free(g->xn);
    spring_free(&g->spring);
    memset(g, 0, sizeof(*g));
}

static inline int integrator_read(PyObject *state, Integrator *g) {
    memset(g, 0, sizeof(*g));
    long n_, m_, N_;
    if (kio_long(state, "n_states", &n_) < 0 || kio_long(state, "n_inputs", &m_) < 0
        || kio_long(state, "substeps", &N_) < 0 || kio_long(state, "yielded_steps", &g->yielded) < 0)
        return -1;
    Py_ssize_t n = g->n = n_, m = g->m = m_, N = g->N = N_;
    PyObject *spring = kio_field(state, "spring");
    if (spring == NULL) return -1;
    int rc = spring_read(spring, &g->spring);
    Py_DECREF(spring);
    if (rc < 0 || kio_doubles(state, "full_rows", &g->full, NULL, n * (n + m + 1)) < 0
        || kio_doubles(state, "held_drift_row", &g->dheld, NULL, n + m + 1) < 0
        || kio_doubles(state, "c_delta", &g->c, NULL, n) < 0 || kio_doubles(state, "d_delta", &g->d, NULL, m) < 0
        || kio_doubles(state, "substep_drift_rows", &g->drows, NULL, N * (n + 2 * m)) < 0
        || kio_doubles(state, "impulse_response", &g->hdesc, NULL, N) < 0
        || kio_doubles(state, "end_rows", &g->erows, NULL, n * (n + 2 * m + N)) < 0
        || kio_doubles(state, "x", &g->x, NULL, n) < 0) {
        integrator_free(g);
        return -1;
    }
    g->v = (double *)calloc((size_t)(n + m + 1), sizeof(double));
    g->w = (double *)calloc((size_t)(n + 2 * m + N), sizeof(double));
    g->qs = (double *)calloc((size_t)(N + 1), sizeof(double));
    g->xn = (double *)calloc((size_t)(n > 0 ? n : 1), sizeof(double));
    if (!g->v || !g->w || !g->qs || !g->xn) { integrator_free(g); PyErr_NoMemory(); return -1; }
    return 0;
}

/* HoldIntegrator.step(u, u_start): u_start NULL holds u over the step; otherwise the inputs ramp. */
static inline const double *integrator_step(Integrator *g, const double *u, const double *u_start) {
    Py_ssize_t n = g->n, m = g->m, N = g->N, nv = n + m + 1;
    double *v = g->v;
    memcpy(v, g->x, sizeof(double) * (size_t)n);
    for (Py_ssize_t j = 0; j < m; j++) v[n + j] = u_start == NULL ? u[j] : 0.5 * (u_start[j] + u[j]);
    Spring *s = &g->spring;
    if (s->law == SPRING_NONE) {
        v[n + m] = 0.0;
        for (Py_ssize_t i = 0; i < n; i++) g->xn[i] = ordered_dot(g->full + i * nv, v, nv);
        memcpy(g->x, g->xn, sizeof(double) * (size_t)n);
        return g->x;
    }
    double q = spring_excess(s);
    v[n + m] = q;
    for (Py_ssize_t i = 0; i < n; i++) g->xn[i] = ordered_dot(g->full + i * nv, v, nv);
    double delta = u_start == NULL ? ordered_dot(g->dheld, v, nv) : ordered_dot(g->c, g->xn, n) + ordered_dot(g->d, u, m);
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
        double free_part = ordered_dot(g->drows + i * nw, w, nw);
        double forced = ordered_dot(g->hdesc + (last - i), qs, i + 1);
        spring_update(s, free_part + forced);
        qs[i + 1] = spring_excess(s);
    }
    memcpy(w + nw, qs, sizeof(double) * (size_t)N);
    Py_ssize_t ne = nw + N;
    for (Py_ssize_t i = 0; i < n; i++) g->xn[i] = ordered_dot(g->erows + i * ne, w, ne);
    memcpy(g->x, g->xn, sizeof(double) * (size_t)n);
    return g->x;
}

/* The state as integrator.HoldIntegratorKernelState's fields (a new dict). */
static inline PyObject *integrator_export(const Integrator *g) {
    Py_ssize_t n = g->n, m = g->m, N = g->N;
    PyObject *d = PyDict_New();
    if (d == NULL) return NULL;
    if (kio_put_long(d, "n_states", (long)n) < 0 || kio_put_long(d, "n_inputs", (long)m) < 0
        || kio_put_long(d, "substeps", (long)N) < 0
        || kio_put_doubles(d, "full_rows", g->full, n * (n + m + 1)) < 0
        || kio_put_doubles(d, "held_drift_row", g->dheld, n + m + 1) < 0
        || kio_put_doubles(d, "c_delta", g->c, n) < 0 || kio_put_doubles(d, "d_delta", g->d, m) < 0
        || kio_put_doubles(d, "substep_drift_rows", g->drows, N * (n + 2 * m)) < 0
        || kio_put_doubles(d, "impulse_response", g->hdesc, N) < 0
        || kio_put_doubles(d, "end_rows", g->erows, n * (n + 2 * m + N)) < 0
        || kio_put_doubles(d, "x", g->x, n) < 0 || kio_put_long(d, "yielded_steps", g->yielded) < 0
        || kio_put(d, "spring", spring_export(&g->spring)) < 0) {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}

#endif
