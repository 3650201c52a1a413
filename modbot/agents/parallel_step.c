/* The PettingZoo view's step (modbot/agents/parallel_env.py), as a CPython extension.
 *
 * Why: the Python step is a dozen NumPy calls and five dict constructions, 4-6 µs against a
 * 55-75 µs env step at the paper's 250 Hz; the interpreter's share of that goes away here. It
 * does exactly what ModbotParallelEnv._step_python does, in the same order and with the same
 * floating-point operations (tests/test_partitions.py compares the two bit for bit):
 *
 *   joint[target] = actions[agent]                 for each agent's action slice
 *   reward, terminated, truncated, info = step_in_place(joint)
 *   rewards: the shared reward, or reward + sum((w - 1) * term) for weighted agents
 *   flat = take(index); observations[agent] = flat[slice]
 *   terminations, truncations, infos: the same value for every agent
 *   owner.agents = [] when the episode ended
 *
 * `plan` is the named tuple ModbotParallelEnv._plan builds once, with the fields PLAN_FIELDS.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

/* targets: ((agent, target, start, length), ...), joint: float64 array, step: step_in_place,
 * agents: possible agents, buffer: float64 observation + tail, views: ((agent, intp index), ...),
 * weighted: ((agent, ((term, w - 1), ...)), ...), owner: the ModbotParallelEnv. */
enum { P_TARGETS, P_JOINT, P_STEP, P_AGENTS, P_BUFFER, P_VIEWS, P_WEIGHTED, P_OWNER,
       P_TERMS_KEY, P_AGENTS_ATTR, P_SIZE };
/* The field names in that order: the module exports them as PLAN_FIELDS, and the Python side
 * builds its plan (a named tuple) from them, so the two cannot drift apart. */
static const char *plan_fields[] = {"targets", "joint", "step", "agents", "buffer", "views",
                                    "weighted", "owner", "terms_key", "agents_attr"};

/* joint[start:start + length] = action where the action is a 1-D float64 or float32 array of that
 * length (a plain copy or exact widening, as NumPy's assignment does); anything else through
 * NumPy's own `joint[target] = action`, with its broadcasting and its errors. */
static int write_action(PyObject *joint, PyObject *entry, PyObject *action) {
    Py_ssize_t start = PyLong_AsSsize_t(PyTuple_GET_ITEM(entry, 2));
    Py_ssize_t length = PyLong_AsSsize_t(PyTuple_GET_ITEM(entry, 3));
    if (start >= 0 && PyArray_Check(action)) {
        PyArrayObject *a = (PyArrayObject *)action;
        int type = PyArray_TYPE(a);
        if (PyArray_NDIM(a) == 1 && PyArray_DIM(a, 0) == length && PyArray_ISNOTSWAPPED(a) &&
            PyArray_ISALIGNED(a) && (type == NPY_DOUBLE || type == NPY_FLOAT)) {
            double *dst = (double *)PyArray_DATA((PyArrayObject *)joint) + start;
            char *src = PyArray_BYTES(a);
            npy_intp stride = PyArray_STRIDE(a, 0);
            for (Py_ssize_t k = 0; k < length; k++, src += stride)
                dst[k] = type == NPY_DOUBLE ? *(double *)src : (double)*(float *)src;
            return 0;
        }
    }
    return PyObject_SetItem(joint, PyTuple_GET_ITEM(entry, 1), action);
}

/* {agent: value for every agent} */
static PyObject *same_for_all(PyObject *agents, PyObject *value) {
    PyObject *dict = PyDict_New();
    if (!dict) return NULL;
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(agents); i++)
        if (PyDict_SetItem(dict, PyTuple_GET_ITEM(agents, i), value) < 0) {
            Py_DECREF(dict);
            return NULL;
        }
    return dict;
}

/* Overwrite the weighted agents' rewards: reward + sum over (term, w - 1) of (w - 1) * term. */
static int weigh_rewards(PyObject *rewards, PyObject *weighted, PyObject *reward, PyObject *info,
                         PyObject *terms_key) {
    PyObject *terms = PyObject_GetItem(info, terms_key);
    if (!terms) return -1;
    int status = -1;
    double base = PyFloat_AsDouble(reward);
    if (base == -1.0 && PyErr_Occurred()) goto done;
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(weighted); i++) {
        PyObject *entry = PyTuple_GET_ITEM(weighted, i);  /* (agent, ((term, dw), ...)) */
        PyObject *extra = PyTuple_GET_ITEM(entry, 1);
        double r = base;
        for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(extra); k++) {
            PyObject *pair = PyTuple_GET_ITEM(extra, k);
            PyObject *term = PyDict_GetItemWithError(terms, PyTuple_GET_ITEM(pair, 0));
            double value = 0.0;
            if (term) {
                value = PyFloat_AsDouble(term);
                if (value == -1.0 && PyErr_Occurred()) goto done;
            } else if (PyErr_Occurred()) {
                goto done;
            }
            r += PyFloat_AS_DOUBLE(PyTuple_GET_ITEM(pair, 1)) * value;
        }
        PyObject *boxed = PyFloat_FromDouble(r);
        if (!boxed || PyDict_SetItem(rewards, PyTuple_GET_ITEM(entry, 0), boxed) < 0) {
            Py_XDECREF(boxed);
            goto done;
        }
        Py_DECREF(boxed);
    }
    status = 0;
done:
    Py_DECREF(terms);
    return status;
}

/* {agent: buffer[index]}: one new float64 array per agent. */
static PyObject *observations(PyObject *plan) {
    const double *buffer = (const double *)PyArray_DATA(
        (PyArrayObject *)PyTuple_GET_ITEM(plan, P_BUFFER));
    PyObject *views = PyTuple_GET_ITEM(plan, P_VIEWS);
    PyObject *dict = PyDict_New();
    for (Py_ssize_t i = 0; dict && i < PyTuple_GET_SIZE(views); i++) {
        PyObject *pair = PyTuple_GET_ITEM(views, i);  /* (agent, index) */
        PyArrayObject *index = (PyArrayObject *)PyTuple_GET_ITEM(pair, 1);
        npy_intp n = PyArray_DIM(index, 0);
        const npy_intp *idx = (const npy_intp *)PyArray_DATA(index);
        PyObject *view = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
        if (view) {
            double *dst = (double *)PyArray_DATA((PyArrayObject *)view);
            for (npy_intp k = 0; k < n; k++) dst[k] = buffer[idx[k]];
        }
        if (!view || PyDict_SetItem(dict, PyTuple_GET_ITEM(pair, 0), view) < 0)
            Py_CLEAR(dict);
        Py_XDECREF(view);
    }
    return dict;
}

static PyObject *step(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != 2 || !PyTuple_Check(args[0]) || PyTuple_GET_SIZE(args[0]) != P_SIZE) {
        PyErr_SetString(PyExc_TypeError, "step(plan, actions): plan from ModbotParallelEnv");
        return NULL;
    }
    PyObject *plan = args[0], *actions = args[1];
    PyObject *targets = PyTuple_GET_ITEM(plan, P_TARGETS), *joint = PyTuple_GET_ITEM(plan, P_JOINT);
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(targets); i++) {
        PyObject *entry = PyTuple_GET_ITEM(targets, i);
        PyObject *action = PyObject_GetItem(actions, PyTuple_GET_ITEM(entry, 0));
        if (!action) return NULL;
        int rc = write_action(joint, entry, action);
        Py_DECREF(action);
        if (rc < 0) return NULL;
    }
    PyObject *result = PyObject_CallOneArg(PyTuple_GET_ITEM(plan, P_STEP), joint);
    if (!result) return NULL;
    if (!PyTuple_Check(result) || PyTuple_GET_SIZE(result) != 4) {
        Py_DECREF(result);
        PyErr_SetString(PyExc_TypeError, "step_in_place must return a 4-tuple");
        return NULL;
    }
    PyObject *reward = PyTuple_GET_ITEM(result, 0), *terminated = PyTuple_GET_ITEM(result, 1),
             *truncated = PyTuple_GET_ITEM(result, 2), *info = PyTuple_GET_ITEM(result, 3);
    PyObject *agents = PyTuple_GET_ITEM(plan, P_AGENTS), *weighted = PyTuple_GET_ITEM(plan, P_WEIGHTED);
    PyObject *out = NULL, *obs = NULL, *terms = NULL, *truncs = NULL, *infos = NULL;
    PyObject *rewards = same_for_all(agents, reward);
    if (!rewards) goto done;
    if (PyTuple_GET_SIZE(weighted) &&
        weigh_rewards(rewards, weighted, reward, info, PyTuple_GET_ITEM(plan, P_TERMS_KEY)) < 0)
        goto done;
    if (!(obs = observations(plan))) goto done;
    if (!(terms = same_for_all(agents, terminated))) goto done;
    if (!(truncs = same_for_all(agents, truncated))) goto done;
    if (!(infos = same_for_all(agents, info))) goto done;
    int ended = PyObject_IsTrue(terminated);
    if (ended == 0) ended = PyObject_IsTrue(truncated);
    if (ended < 0) goto done;
    if (ended) {
        PyObject *empty = PyList_New(0);
        int rc = empty ? PyObject_SetAttr(PyTuple_GET_ITEM(plan, P_OWNER),
                                          PyTuple_GET_ITEM(plan, P_AGENTS_ATTR), empty) : -1;
        Py_XDECREF(empty);
        if (rc < 0) goto done;
    }
    out = PyTuple_Pack(5, obs, rewards, terms, truncs, infos);
done:
    Py_XDECREF(obs);
    Py_XDECREF(rewards);
    Py_XDECREF(terms);
    Py_XDECREF(truncs);
    Py_XDECREF(infos);
    Py_DECREF(result);
    return out;
}

static PyObject *observe(PyObject *module, PyObject *plan) {
    (void)module;
    if (!PyTuple_Check(plan) || PyTuple_GET_SIZE(plan) != P_SIZE) {
        PyErr_SetString(PyExc_TypeError, "observe(plan): plan from ModbotParallelEnv");
        return NULL;
    }
    return observations(plan);
}

static PyMethodDef methods[] = {
    {"step", (PyCFunction)(void (*)(void))step, METH_FASTCALL,
     "step(plan, actions) -> (observations, rewards, terminations, truncations, infos)"},
    {"observe", observe, METH_O, "observe(plan) -> observations"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "modbot_parallel_step", "modbot's PettingZoo step, compiled.", -1,
    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_modbot_parallel_step(void) {
    import_array();
    PyObject *module = PyModule_Create(&module_def);
    if (!module) return NULL;
    PyObject *fields = PyTuple_New(P_SIZE);
    if (!fields) goto fail;
    for (Py_ssize_t i = 0; i < P_SIZE; i++) {
        PyObject *name = PyUnicode_FromString(plan_fields[i]);
        if (!name) {
            Py_DECREF(fields);
            goto fail;
        }
        PyTuple_SET_ITEM(fields, i, name);
    }
    if (PyModule_AddObject(module, "PLAN_FIELDS", fields) < 0) {
        Py_DECREF(fields);
        goto fail;
    }
    return module;
fail:
    Py_DECREF(module);
    return NULL;
}
