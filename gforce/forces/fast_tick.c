/* gforce: the fast backend's one-call tick as a CPython extension (see fast.py).
 *
 * One object per allocator, built once from the structure's buffers and constants; its
 * method tick(G, w, J_h, x_ref, tau0) does in C what the allocator's fused prefix and
 * FastBackend.fused_solve do in Python -- the argument checks, the force band of the
 * tick's magnitude, the buffer writes, the solver's packed call (through the ctypes
 * library's function pointer: the solver itself is not compiled in here), the copy of
 * the check's record and the ForceSolution around it -- and returns the solution, or
 * None for any tick it does not answer (the allocator's ordinary path then checks,
 * solves and explains).  Its answers are those of the Python path, bit for bit.
 *
 * State shared with the backend's Python paths lives in the settings buffer:
 * settings[12] is the owner of the G in the data buffer (1: this object, whose copy is
 * g_copy), settings[13] whether the last solve ended "solved" (the warm start). */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>
#include <string.h>
#include <time.h>

#define GF_TICK_ABI 2
#define GF_OWNER_TICK 1.0

typedef int (*packed_fn)(void **);

typedef struct {
    PyObject_HEAD
    packed_fn fn;
    void *arg;
    PyObject *keep;            /* every object whose memory or value is used below */
    double *settings, *chk, *out, *gbuf, *wbuf, *x_in, *t_in, *j_in, *ug, *hg;
    const double *tmax, *tmin, *j_default;
    int n, d, m, k, has_aux, it_at, xr_at, track, warm_opt, scalable, jp, jm, bits;
    double tol, floor_, floor_ref, lo, hi, top;
    PyObject *cls, *field, *problem, *meta, *J_default, *zeros_m, *status, *name;
    PyObject *g_copy;          /* owned: the read-only copy of the G in the buffer */
} TickObject;

static PyObject *k_x, *k_lazy, *empty;

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* the float64 array `o` (exact type) of shape (d0,) or (d0, d1), aligned, native order:
 * its data, contiguous, or NULL if it is not one (*tmp: a contiguous copy to release) */
static const double *input(PyObject *o, int nd, npy_intp d0, npy_intp d1, PyObject **tmp) {
    PyArrayObject *a;
    if (!PyArray_CheckExact(o)) return NULL;
    a = (PyArrayObject *)o;
    if (PyArray_TYPE(a) != NPY_DOUBLE || PyArray_NDIM(a) != nd || PyArray_DIM(a, 0) != d0
        || (nd == 2 && PyArray_DIM(a, 1) != d1) || !PyArray_ISNOTSWAPPED(a))
        return NULL;
    if (PyArray_IS_C_CONTIGUOUS(a) && PyArray_ISALIGNED(a)) return PyArray_DATA(a);
    *tmp = PyArray_NewCopy(a, NPY_CORDER);
    if (*tmp == NULL) { PyErr_Clear(); return NULL; }
    return PyArray_DATA((PyArrayObject *)*tmp);
}

/* a new read-only (d0,) or (d0, d1) float64 array copied from `src` */
static PyObject *frozen_copy(const double *src, int nd, npy_intp d0, npy_intp d1) {
    npy_intp dims[2] = {d0, d1};
    PyObject *a = PyArray_SimpleNew(nd, dims, NPY_DOUBLE);
    if (a == NULL) return NULL;
    memcpy(PyArray_DATA((PyArrayObject *)a), src, sizeof(double) * (size_t)(d0 * (nd == 2 ? d1 : 1)));
    PyArray_CLEARFLAGS((PyArrayObject *)a, NPY_ARRAY_WRITEABLE);
    return a;
}

/* a view of R[at : at + d0 (d1)] */
static PyObject *view(PyObject *R, npy_intp at, int nd, npy_intp d0, npy_intp d1, int frozen) {
    npy_intp dims[2] = {d0, d1};
    double *p = (double *)PyArray_DATA((PyArrayObject *)R) + at;
    PyObject *v = PyArray_SimpleNewFromData(nd, dims, NPY_DOUBLE, p);
    if (v == NULL) return NULL;
    Py_INCREF(R);
    if (PyArray_SetBaseObject((PyArrayObject *)v, R) < 0) { Py_DECREF(v); return NULL; }
    if (frozen) PyArray_CLEARFLAGS((PyArrayObject *)v, NPY_ARRAY_WRITEABLE);
    return v;
}

static int finite_sum(const double *v, long n) {
    double s = 0.0;
    long i;
    for (i = 0; i < n; ++i) s += v[i] * 0.0;
    return s == 0.0;
}

static PyObject *Tick_tick(TickObject *self, PyObject *const *args, Py_ssize_t nargs) {
    PyObject *G, *w, *J_h, *x_ref, *tau0;
    PyObject *tG = NULL, *tw = NULL, *tJ = NULL, *tx = NULL, *tt = NULL;
    PyObject *R = NULL, *x = NULL, *J = NULL, *tau = NULL, *xr = NULL, *wc = NULL, *tq = NULL;
    PyObject *aux = NULL, *rec = NULL, *sol = NULL, *dict, *result = Py_None;
    const double *Gp, *wp, *Jp = NULL, *tp = NULL, *xp = NULL;
    double t_start = now(), t0, t1, a = 0.0, fl, F = 1.0, inv = 1.0, fin = 0.0;
    int n = self->n, d = self->d, m = self->m, i, r, flags = 0, code, default_ref = 0;
    npy_intp x_at, t_at, J_at, J_end, tq_end, end;

    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "tick(G, w, J_h, x_ref, tau0) takes 5 arguments");
        return NULL;
    }
    G = args[0]; w = args[1]; J_h = args[2]; x_ref = args[3]; tau0 = args[4];
    Py_INCREF(Py_None);
    if ((wp = input(w, 1, d, 0, &tw)) == NULL) goto done;
    if ((Gp = input(G, 2, d, n, &tG)) == NULL) goto done;
    /* the magnitude as Scaling.prepare finds it: max |w| (and a given x_ref), at least
     * the floor (track's default reference: at least |x_o^d|) */
    for (i = 0; i < d; ++i) {
        double t = fabs(wp[i]);
        fin += t * 0.0;
        if (t > a) a = t;
    }
    fl = self->floor_;
    if (self->track) {
        if (x_ref == Py_None) {
            default_ref = 1;
            fl = self->floor_ref;
        } else {
            if ((xp = input(x_ref, 1, n, 0, &tx)) == NULL) goto done;
            for (i = 0; i < n; ++i) {
                double t = fabs(xp[i]);
                fin += t * 0.0;
                if (t > a) a = t;
            }
        }
    } else if (x_ref != Py_None) goto done;
    if (fin != 0.0) goto done;            /* inf or NaN: the ordinary path names it */
    if (fl > a) a = fl;
    if (!(a == 0.0 || (1.0 <= a && a < self->top))) {
        int e;
        if (!self->scalable || default_ref || !(self->lo <= a && a < self->hi)) goto done;
        frexp(a, &e);                     /* band j = floor((e - 1) / bits), F = 2^(bits j) */
        F = ldexp(1.0, self->bits * (int)floor((e - 1) / (double)self->bits));
        inv = 1.0 / F;
    }
    if (J_h != Py_None && (Jp = input(J_h, 2, n, m, &tJ)) == NULL) goto done;
    if (tau0 != Py_None && (tp = input(tau0, 1, m, 0, &tt)) == NULL) goto done;
    if (F != 1.0 && ((Jp && !finite_sum(Jp, (long)n * m)) || (tp && !finite_sum(tp, m))))
        goto done;
    /* G: written when it is not the one in the buffer (finiteness is checked in C) */
    if (self->settings[12] != GF_OWNER_TICK || self->g_copy == NULL
        || memcmp(PyArray_DATA((PyArrayObject *)self->g_copy), Gp,
                  sizeof(double) * (size_t)(d * n)) != 0) {
        PyObject *c = frozen_copy(Gp, 2, d, n);
        if (c == NULL) goto fail;
        Py_XSETREF(self->g_copy, c);
        memcpy(self->gbuf, Gp, sizeof(double) * (size_t)(d * n));
        self->settings[12] = GF_OWNER_TICK;
    }
    if (F == 1.0) {
        memcpy(self->wbuf, wp, sizeof(double) * d);
        if (Jp) { memcpy(self->j_in, Jp, sizeof(double) * (size_t)(n * m)); flags |= 8; }
        if (tp) { memcpy(self->t_in, tp, sizeof(double) * m); flags |= 4; }
    } else {
        for (i = 0; i < d; ++i) self->wbuf[i] = wp[i] * inv;
        if ((wc = frozen_copy(wp, 1, d, 0)) == NULL) goto fail;
        PyArray_ENABLEFLAGS((PyArrayObject *)wc, NPY_ARRAY_WRITEABLE);
        if (Jp && (J = frozen_copy(Jp, 2, n, m)) == NULL) goto fail;
        if (tp) {
            if ((tau = frozen_copy(tp, 1, m, 0)) == NULL) goto fail;
            PyArray_ENABLEFLAGS((PyArrayObject *)tau, NPY_ARRAY_WRITEABLE);
        }
    }
    if (self->jp >= 0 || self->jm >= 0) {
        /* the torque-limit rows (F = 1 only: limits make a problem not homogeneous):
         * +-J_h^T in Ug, the bounds less tau0 in hg */
        const double *Js = Jp ? Jp : self->j_default;
        for (r = 0; r < m; ++r) {
            double t = tp ? tp[r] : 0.0;
            if (self->jp >= 0) {
                double *row = self->ug + (long)(self->jp + r) * n;
                for (i = 0; i < n; ++i) row[i] = Js[(long)i * m + r];
                self->hg[self->jp + r] = self->tmax[r] - t;
            }
            if (self->jm >= 0) {
                double *row = self->ug + (long)(self->jm + r) * n;
                for (i = 0; i < n; ++i) row[i] = -Js[(long)i * m + r];
                self->hg[self->jm + r] = t - self->tmin[r];
            }
        }
    }
    if (self->track) {
        if (default_ref) flags |= 1;
        else {
            if (F == 1.0) memcpy(self->x_in, xp, sizeof(double) * n);
            else {
                for (i = 0; i < n; ++i) self->x_in[i] = xp[i] * inv;
                if ((xr = frozen_copy(xp, 1, n, 0)) == NULL) goto fail;
                PyArray_ENABLEFLAGS((PyArrayObject *)xr, NPY_ARRAY_WRITEABLE);
            }
            flags |= 2;
        }
    }
    self->settings[7] = (self->warm_opt && self->settings[13] != 0.0) ? 1.0 : 0.0;
    self->settings[9] = flags;
    self->settings[10] = self->tol;
    t0 = now();
    code = self->fn(self->arg);
    t1 = now();
    if (code != 1 && code != 6) {
        self->settings[13] = 0.0;
        if (code == 7) self->settings[12] = 0.0;   /* not finite: G's owner is unknown */
        goto done;
    }
    self->settings[13] = code == 1 ? 1.0 : 0.0;
    /* one copy holds the tick's results (res, worst, tol, margins, xref, x, w; then the
     * given tau0, J_h and tau = J_h^T x + tau0 when C copied them) */
    x_at = self->xr_at + n;
    t_at = x_at + n + d;
    J_at = t_at + m;
    J_end = J_at + (npy_intp)n * m;
    tq_end = J_end + m;
    end = (flags & 8) ? tq_end : ((flags & 4) ? J_at : t_at);
    {
        npy_intp dims[1] = {end};
        R = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
        if (R == NULL) goto fail;
        memcpy(PyArray_DATA((PyArrayObject *)R), self->chk, sizeof(double) * (size_t)end);
        if (F != 1.0) {
            double *Rp = PyArray_DATA((PyArrayObject *)R);
            for (i = 0; i < end; ++i) Rp[i] *= F;
        }
    }
    if ((x = view(R, x_at, 1, n, 0, 0)) == NULL) goto fail;
    if (flags & 8) {
        if ((J = view(R, J_at, 2, n, m, 1)) == NULL) goto fail;
        if ((tq = view(R, J_end, 1, m, 0, 0)) == NULL) goto fail;
    }
    if ((flags & 4) && (tau = view(R, t_at, 1, m, 0, 0)) == NULL) goto fail;
    if ((flags & 2) && F == 1.0 && (xr = view(R, self->xr_at, 1, n, 0, 0)) == NULL) goto fail;
    if (J == NULL) { J = self->J_default; Py_INCREF(J); }
    if (tau == NULL) { tau = self->zeros_m; Py_INCREF(tau); }
    if (self->has_aux) {
        if ((aux = PyFloat_FromDouble(self->out[n] * F)) == NULL) goto fail;
    } else { aux = Py_None; Py_INCREF(aux); }
    {
        PyObject *it = PyLong_FromLong((long)self->out[self->it_at]);
        PyObject *ts = PyFloat_FromDouble(t1 - t0);
        PyObject *tt_ = PyFloat_FromDouble(now() - t_start);
        PyObject *st = PyTuple_GetItem(self->status, code);
        if (it == NULL || ts == NULL || tt_ == NULL || st == NULL) {
            Py_XDECREF(it); Py_XDECREF(ts); Py_XDECREF(tt_);
            goto fail;
        }
        rec = PyTuple_New(16);
        if (rec == NULL) { Py_DECREF(it); Py_DECREF(ts); Py_DECREF(tt_); goto fail; }
#define SET(i, o) (Py_INCREF(o), PyTuple_SET_ITEM(rec, i, o))
#define PUT(i, o) PyTuple_SET_ITEM(rec, i, o)
        SET(0, self->field); PUT(1, it); PUT(2, ts); PUT(3, tt_); SET(4, self->name);
        SET(5, st); PUT(6, aux); aux = NULL; SET(7, self->problem); SET(8, R);
        SET(9, self->meta); SET(10, self->g_copy); PUT(11, J); J = NULL;
        PUT(12, tau); tau = NULL;
        if (xr) { PUT(13, xr); xr = NULL; } else SET(13, Py_None);
        if (wc) { PUT(14, wc); wc = NULL; } else SET(14, Py_None);
        if (tq) { PUT(15, tq); tq = NULL; } else SET(15, Py_None);
#undef SET
#undef PUT
    }
    sol = PyBaseObject_Type.tp_new((PyTypeObject *)self->cls, empty, NULL);
    if (sol == NULL) goto fail;
    dict = PyObject_GenericGetDict(sol, NULL);
    if (dict == NULL) goto fail;
    r = PyDict_SetItem(dict, k_x, x) < 0 || PyDict_SetItem(dict, k_lazy, rec) < 0;
    Py_DECREF(dict);
    if (r) goto fail;
    Py_DECREF(result);
    result = sol;
    sol = NULL;
    goto done;
fail:
    Py_DECREF(result);
    result = NULL;
done:
    Py_XDECREF(tG); Py_XDECREF(tw); Py_XDECREF(tJ); Py_XDECREF(tx); Py_XDECREF(tt);
    Py_XDECREF(R); Py_XDECREF(x); Py_XDECREF(J); Py_XDECREF(tau); Py_XDECREF(xr);
    Py_XDECREF(wc); Py_XDECREF(tq); Py_XDECREF(aux); Py_XDECREF(rec); Py_XDECREF(sol);
    return result;
}

/* Tick(fn, arg, keep, arrays, ints, doubles, objects): see fast.py's _tick_object */
static int Tick_init(TickObject *self, PyObject *args, PyObject *kw) {
    unsigned long long fn, arg;
    PyObject *keep, *arrays, *ints, *doubles, *objects;
    double **ptrs[] = {&self->settings, &self->chk, &self->out, &self->gbuf, &self->wbuf,
                       &self->x_in, &self->t_in, &self->j_in, &self->ug, &self->hg,
                       (double **)&self->tmax, (double **)&self->tmin,
                       (double **)&self->j_default};
    int *iv[] = {&self->n, &self->d, &self->m, &self->k, &self->has_aux, &self->it_at,
                 &self->xr_at, &self->track, &self->warm_opt, &self->scalable, &self->jp,
                 &self->jm, &self->bits};
    double *dv[] = {&self->tol, &self->floor_, &self->floor_ref, &self->lo, &self->hi,
                    &self->top};
    PyObject **ov[] = {&self->cls, &self->field, &self->problem, &self->meta,
                       &self->J_default, &self->zeros_m, &self->status, &self->name};
    Py_ssize_t i;
    if (kw != NULL && PyDict_Size(kw)) {
        PyErr_SetString(PyExc_TypeError, "Tick takes no keyword arguments");
        return -1;
    }
    if (!PyArg_ParseTuple(args, "KKOO!O!O!O!", &fn, &arg, &keep, &PyTuple_Type, &arrays,
                          &PyTuple_Type, &ints, &PyTuple_Type, &doubles, &PyTuple_Type,
                          &objects))
        return -1;
    if (PyTuple_GET_SIZE(arrays) != 13 || PyTuple_GET_SIZE(ints) != 13
        || PyTuple_GET_SIZE(doubles) != 6 || PyTuple_GET_SIZE(objects) != 8) {
        PyErr_SetString(PyExc_ValueError, "Tick: wrong number of constants");
        return -1;
    }
    for (i = 0; i < 13; ++i) {
        PyObject *o = PyTuple_GET_ITEM(arrays, i);
        if (o == Py_None) { *ptrs[i] = NULL; continue; }
        if (!PyArray_Check(o) || PyArray_TYPE((PyArrayObject *)o) != NPY_DOUBLE
            || !PyArray_IS_C_CONTIGUOUS((PyArrayObject *)o)) {
            PyErr_Format(PyExc_ValueError, "Tick: array %zd is not a contiguous float64 array",
                         i);
            return -1;
        }
        *ptrs[i] = PyArray_DATA((PyArrayObject *)o);
    }
    for (i = 0; i < 13; ++i) {
        long v = PyLong_AsLong(PyTuple_GET_ITEM(ints, i));
        if (v == -1 && PyErr_Occurred()) return -1;
        *iv[i] = (int)v;
    }
    for (i = 0; i < 6; ++i) {
        double v = PyFloat_AsDouble(PyTuple_GET_ITEM(doubles, i));
        if (v == -1.0 && PyErr_Occurred()) return -1;
        *dv[i] = v;
    }
    for (i = 0; i < 8; ++i) {
        PyObject *o = PyTuple_GET_ITEM(objects, i);
        Py_INCREF(o);
        Py_XSETREF(*ov[i], o);
    }
    if (!PyType_Check(self->cls) || !PyTuple_Check(self->status)
        || PyTuple_GET_SIZE(self->status) < 9) {
        PyErr_SetString(PyExc_ValueError, "Tick: bad class or status names");
        return -1;
    }
    Py_INCREF(keep);
    Py_XSETREF(self->keep, PyTuple_Pack(2, keep, arrays));
    if (self->keep == NULL) return -1;
    self->fn = (packed_fn)(uintptr_t)fn;
    self->arg = (void *)(uintptr_t)arg;
    return 0;
}

static void Tick_dealloc(TickObject *self) {
    Py_XDECREF(self->keep); Py_XDECREF(self->cls); Py_XDECREF(self->field);
    Py_XDECREF(self->problem); Py_XDECREF(self->meta); Py_XDECREF(self->J_default);
    Py_XDECREF(self->zeros_m); Py_XDECREF(self->status); Py_XDECREF(self->name);
    Py_XDECREF(self->g_copy);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *Tick_forget(TickObject *self, PyObject *unused) {
    (void)unused;
    Py_CLEAR(self->g_copy);
    Py_RETURN_NONE;
}

static PyMethodDef Tick_methods[] = {
    {"tick", (PyCFunction)(void (*)(void))Tick_tick, METH_FASTCALL,
     "tick(G, w, J_h, x_ref, tau0) -> ForceSolution or None: one fused tick"},
    {"forget", (PyCFunction)Tick_forget, METH_NOARGS, "drop the copy of the last G"},
    {NULL, NULL, 0, NULL}};

static PyTypeObject TickType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "_gforce_fast_tick.Tick",
    .tp_basicsize = sizeof(TickObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "The fast backend's one-call tick (gforce.forces.fast).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Tick_init,
    .tp_dealloc = (destructor)Tick_dealloc,
    .tp_methods = Tick_methods,
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_gforce_fast_tick",
                                    "The fast backend's one-call tick.", -1, NULL,
                                    NULL, NULL, NULL, NULL};

int gf_tick_abi(void) { return GF_TICK_ABI; }

PyMODINIT_FUNC PyInit__gforce_fast_tick(void) {
    PyObject *mod;
    import_array();
    if (PyType_Ready(&TickType) < 0) return NULL;
    k_x = PyUnicode_InternFromString("x");
    k_lazy = PyUnicode_InternFromString("_lazy");
    empty = PyTuple_New(0);
    if (k_x == NULL || k_lazy == NULL || empty == NULL) return NULL;
    mod = PyModule_Create(&module);
    if (mod == NULL) return NULL;
    Py_INCREF(&TickType);
    if (PyModule_AddObject(mod, "Tick", (PyObject *)&TickType) < 0) {
        Py_DECREF(&TickType);
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
