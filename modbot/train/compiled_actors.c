/* The agents' deterministic joint action, as a CPython extension (modbot/train/inference.py).
 *
 * Why: evaluation, sweeps and traces step a 60-100 µs env; NumPy spends 15-30 µs per step on the
 * normalizer and a few 64-unit MLPs (a dozen calls of ~1 µs each, not arithmetic). This does the
 * same in one call:
 *
 *   norm  = float32(clip((obs - mean) / std, -clip, clip))      (float32(obs) when disabled)
 *   input = concatenate([norm, float32(previous_action), [0]])  gathered per agent
 *   x     = activation(x @ W + b) for each layer (float32, as SB3's predict computes)
 *   action[agent's indices] = x
 *
 * The normalizer is bit for bit NumPy's (double arithmetic, then rounded); the layers accumulate
 * in float32 in input order, so they match NumPy's float32 matmul to rounding (~1e-7), not bit
 * for bit (tests/test_training.py).
 *
 * plan = (mean float64 | None, std float64 | None, clip, agents), agents = ((input intp,
 * output intp, layers), ...), layers = ((W float32 (in, out), b float32 (out,), activation), ...)
 * with activation 0 none, 1 relu, 2 tanh, 3 clip to [-1, 1].
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#define MAX_WIDTH 4096 /* widest layer input or output; checked by `check` */

static const void *data(PyObject *array) { return PyArray_DATA((PyArrayObject *)array); }
static npy_intp length(PyObject *array) { return PyArray_SIZE((PyArrayObject *)array); }

static int is_array(PyObject *o, int type, int ndim) {
    return PyArray_Check(o) && PyArray_TYPE((PyArrayObject *)o) == type &&
           PyArray_NDIM((PyArrayObject *)o) == ndim && PyArray_IS_C_CONTIGUOUS((PyArrayObject *)o) &&
           PyArray_ISALIGNED((PyArrayObject *)o) && PyArray_ISNOTSWAPPED((PyArrayObject *)o);
}

static int fail(const char *message) {
    PyErr_SetString(PyExc_ValueError, message);
    return -1;
}

/* The plan's arrays have the types, shapes and index ranges the loops below rely on. */
static int check(PyObject *plan, npy_intp n_obs, npy_intp n_prev, npy_intp n_action) {
    if (!PyTuple_Check(plan) || PyTuple_GET_SIZE(plan) != 4)
        return fail("plan: (mean, std, clip, agents)");
    PyObject *mean = PyTuple_GET_ITEM(plan, 0), *std = PyTuple_GET_ITEM(plan, 1);
    if (mean != Py_None && (!is_array(mean, NPY_DOUBLE, 1) || !is_array(std, NPY_DOUBLE, 1) ||
                            length(mean) != n_obs || length(std) != n_obs))
        return fail("plan: mean and std are float64 arrays of the observation's size");
    if (n_obs + n_prev + 1 > MAX_WIDTH) return fail("observation too large");
    PyObject *agents = PyTuple_GET_ITEM(plan, 3);
    if (!PyTuple_Check(agents)) return fail("plan: agents is a tuple");
    for (Py_ssize_t a = 0; a < PyTuple_GET_SIZE(agents); a++) {
        PyObject *agent = PyTuple_GET_ITEM(agents, a);
        if (!PyTuple_Check(agent) || PyTuple_GET_SIZE(agent) != 3) return fail("plan: agent");
        PyObject *in = PyTuple_GET_ITEM(agent, 0), *out = PyTuple_GET_ITEM(agent, 1),
                 *layers = PyTuple_GET_ITEM(agent, 2);
        if (!is_array(in, NPY_INTP, 1) || !is_array(out, NPY_INTP, 1) || !PyTuple_Check(layers))
            return fail("plan: agent indices are intp arrays, layers a tuple");
        const npy_intp *idx = data(in), *odx = data(out);
        for (npy_intp k = 0; k < length(in); k++)
            if (idx[k] < 0 || idx[k] > n_obs + n_prev) return fail("plan: input index range");
        for (npy_intp k = 0; k < length(out); k++)
            if (odx[k] < 0 || odx[k] >= n_action) return fail("plan: output index range");
        npy_intp width = length(in);
        for (Py_ssize_t l = 0; l < PyTuple_GET_SIZE(layers); l++) {
            PyObject *layer = PyTuple_GET_ITEM(layers, l);
            if (!PyTuple_Check(layer) || PyTuple_GET_SIZE(layer) != 3) return fail("plan: layer");
            PyObject *w = PyTuple_GET_ITEM(layer, 0), *b = PyTuple_GET_ITEM(layer, 1);
            if (!is_array(w, NPY_FLOAT, 2) || !is_array(b, NPY_FLOAT, 1) ||
                PyArray_DIM((PyArrayObject *)w, 0) != width ||
                PyArray_DIM((PyArrayObject *)w, 1) != length(b) || length(b) > MAX_WIDTH)
                return fail("plan: layer shapes");
            width = length(b);
        }
        if (width != length(out)) return fail("plan: last layer's size is the agent's action's");
    }
    return 0;
}

/* y = activation(x @ W + b); W is (n_in, n_out) row-major: the inner loop runs over outputs, so
 * it vectorizes while each output still sums its inputs in order. */
static void layer(const float *restrict x, npy_intp n_in, const float *restrict w,
                  const float *restrict b, npy_intp n_out,
                  long activation, float *restrict y) {
    for (npy_intp o = 0; o < n_out; o++) y[o] = 0.0f;
    for (npy_intp i = 0; i < n_in; i++) {
        const float xi = x[i], *row = w + i * n_out;
        for (npy_intp o = 0; o < n_out; o++) y[o] += xi * row[o];
    }
    for (npy_intp o = 0; o < n_out; o++) {
        float v = y[o] + b[o];
        if (activation == 1) v = v > 0.0f ? v : 0.0f;
        else if (activation == 2) v = tanhf(v);
        else if (activation == 3) v = v < -1.0f ? -1.0f : (v > 1.0f ? 1.0f : v);
        y[o] = v;
    }
}

/* act(plan, obs, previous_action, n_action) -> float64 joint action */
static PyObject *act(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "act(plan, obs, previous_action, n_action)");
        return NULL;
    }
    PyObject *plan = args[0];
    PyObject *obs = PyArray_FROMANY(args[1], NPY_DOUBLE, 1, 1, NPY_ARRAY_CARRAY_RO);
    if (!obs) return NULL;
    PyObject *prev = PyArray_FROMANY(args[2], NPY_DOUBLE, 1, 1, NPY_ARRAY_CARRAY_RO);
    npy_intp n_action = PyLong_AsSsize_t(args[3]);
    PyObject *action = NULL;
    if (!prev || (n_action < 0 && PyErr_Occurred())) goto done;
    npy_intp n_obs = length(obs), n_prev = length(prev);
    if (check(plan, n_obs, n_prev, n_action) < 0) goto done;

    float source[MAX_WIDTH], x[MAX_WIDTH], y[MAX_WIDTH];
    const double *o = data(obs), *p = data(prev);
    PyObject *mean = PyTuple_GET_ITEM(plan, 0);
    if (mean == Py_None) {
        for (npy_intp i = 0; i < n_obs; i++) source[i] = (float)o[i];
    } else {
        const double *m = data(mean), *s = data(PyTuple_GET_ITEM(plan, 1));
        const double clip = PyFloat_AsDouble(PyTuple_GET_ITEM(plan, 2));
        for (npy_intp i = 0; i < n_obs; i++) {
            double v = (o[i] - m[i]) / s[i];
            if (!isnan(v)) v = v < -clip ? -clip : (v > clip ? clip : v); /* NaN stays, as in NumPy */
            source[i] = (float)v;
        }
    }
    for (npy_intp i = 0; i < n_prev; i++) source[n_obs + i] = (float)p[i];
    source[n_obs + n_prev] = 0.0f; /* what padding indices read */

    npy_intp dims[1] = {n_action};
    action = PyArray_ZEROS(1, dims, NPY_DOUBLE, 0);
    if (!action) goto done;
    double *out = (double *)PyArray_DATA((PyArrayObject *)action);
    PyObject *agents = PyTuple_GET_ITEM(plan, 3);
    for (Py_ssize_t a = 0; a < PyTuple_GET_SIZE(agents); a++) {
        PyObject *agent = PyTuple_GET_ITEM(agents, a), *layers = PyTuple_GET_ITEM(agent, 2);
        const npy_intp *idx = data(PyTuple_GET_ITEM(agent, 0));
        npy_intp width = length(PyTuple_GET_ITEM(agent, 0));
        for (npy_intp k = 0; k < width; k++) x[k] = source[idx[k]];
        for (Py_ssize_t l = 0; l < PyTuple_GET_SIZE(layers); l++) {
            PyObject *ly = PyTuple_GET_ITEM(layers, l), *b = PyTuple_GET_ITEM(ly, 1);
            npy_intp n_out = length(b);
            layer(x, width, data(PyTuple_GET_ITEM(ly, 0)), data(b), n_out,
                  PyLong_AsLong(PyTuple_GET_ITEM(ly, 2)), y);
            memcpy(x, y, (size_t)n_out * sizeof(float));
            width = n_out;
        }
        const npy_intp *odx = data(PyTuple_GET_ITEM(agent, 1));
        for (npy_intp k = 0; k < width; k++) out[odx[k]] = (double)x[k];
    }
done:
    Py_DECREF(obs);
    Py_XDECREF(prev);
    return action;
}

static PyMethodDef methods[] = {
    {"act", (PyCFunction)(void (*)(void))act, METH_FASTCALL,
     "act(plan, obs, previous_action, n_action) -> the agents' joint action (float64)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "modbot_compiled_actors", "modbot's agents' actors, compiled.", -1,
    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_modbot_compiled_actors(void) {
    import_array();
    return PyModule_Create(&module_def);
}
