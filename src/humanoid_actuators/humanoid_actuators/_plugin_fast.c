/*
 * Compiled fast path of the per-physics-step actuator/battery plugin (see plugin.py).
 *
 * One call does, for the n joints: the PD law, the torque clip of ActuatorModel.clip (motor
 * eq. (1)-(3) with i_d = 0, U10 saturation, current and gearbox limits, as in
 * ActuatorModel._bounds), the bus power of eq. (4) (Battery.power_drawn) and the bus voltage of
 * eq. (5) with the 50 % floor (Battery.bus_state with v_init = full voltage).
 *
 * Every floating-point operation is the one numpy performs, in the same order (including the
 * order of numpy's pairwise summation), and the module is built with -ffp-contract=off (no fused
 * multiply-add), so the results are bitwise those of the numpy model; NaN propagates through the
 * clip as with np.maximum/np.minimum.
 *
 * Python signature (METH_FASTCALL; arrays: 1-D, aligned, native, C-contiguous numpy arrays):
 *
 *   step(constants, q, qd, q_des, qd_des, tau_ff, kp, kd, damping, bus_voltage,
 *        tau_requested, tau_applied, saturated, saturated_steps)
 *     -> (tau_requested, tau_applied, saturated, power, bus_voltage, floor_active)
 *
 * constants: float64 (ROW_COUNT * n + BATTERY_COUNT,), rows as in enum row below;
 * q .. kd: float64 (n,); tau_requested, tau_applied: float64 (n,), written;
 * saturated: bool (n,), written; saturated_steps: int64 (n,), incremented, or None.
 * n is the length of tau_requested. An argument of another type, dtype or shape raises
 * TypeError before anything is written (plugin.py then takes the numpy path); a non-finite power
 * raises ValueError after the outputs are written, like Battery.bus_state.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <math.h>
#include <stdint.h>
#include <string.h>

/* Bumped whenever the signature or the constants layout changes (plugin.py checks it). */
#define ABI_VERSION 1
/* Largest joint count (stack arrays for the power sums). */
#define MAX_JOINTS 256

/* Rows of per-joint constants (the upper-bound half of ActuatorModel's doubled arrays). */
enum row {
    ROW_ELECTRICAL,           /* p x gear: electrical rad/s per joint rad/s */
    ROW_INDUCTANCE_SQ,        /* L^2 */
    ROW_RESISTANCE_SQ,        /* R^2 */
    ROW_INDUCTANCE_FLUX_SQ,   /* (L lambda)^2 */
    ROW_RESISTANCE_FLUX,      /* R lambda */
    ROW_CURRENT_LIMIT,        /* min(driver limit, gearbox current), A */
    ROW_SATURATION_CLIP,      /* min(i_sat, current limit), A */
    ROW_LINEAR_GAIN,          /* k_t r: joint N m per A above saturation */
    ROW_SATURATING_GAIN,      /* k_t (1 - r) */
    ROW_COUNT
};

/* Battery scalars after the rows. */
enum battery {
    BATTERY_FULL_VOLTAGE,
    BATTERY_FLOOR_VOLTAGE,
    BATTERY_RESISTANCE,
    BATTERY_EFFICIENCY,
    BATTERY_COUNT
};

enum argument {
    ARG_CONSTANTS, ARG_Q, ARG_QD, ARG_Q_DES, ARG_QD_DES, ARG_TAU_FF, ARG_KP, ARG_KD,
    ARG_DAMPING, ARG_BUS_VOLTAGE, ARG_TAU_REQUESTED, ARG_TAU_APPLIED, ARG_SATURATED,
    ARG_SATURATED_STEPS, ARG_COUNT
};

/* np.maximum / np.minimum: a NaN in either operand is the result. */
static inline double
np_maximum(double a, double b)
{
    return (a >= b || isnan(a)) ? a : b;
}

static inline double
np_minimum(double a, double b)
{
    return (a <= b || isnan(a)) ? a : b;
}

/*
 * Upper end of the joint torque interval at signed electrical speed w (rad/s): ActuatorModel.
 * _bounds for one entry. Voltage limit, the exact dq form of eq. (2)-(3) (with the sign
 * coupling), V = V_bus / sqrt 3:
 *     (R^2 + w^2 L^2) i^2 + 2 R w lambda i + (w^2 lambda^2 - V^2) <= 0,
 * upper root i = (-R w lambda + sqrt(V^2 a - w^4 L^2 lambda^2)) / a, a = R^2 + w^2 L^2, the
 * discriminant floored at 0 (the vertex above the no-load speed); then the current limit
 * (driver or gearbox) and the torque of eq. (1) with the U10 saturation,
 *     tau = k_t (r i + (1 - r) clip(i, -i_sat, i_sat)).
 * The lower end is the odd mirror, lo(w) = -upper(-w) (exact in IEEE arithmetic).
 */
static inline double
upper_torque(const double *k, Py_ssize_t n, Py_ssize_t j, double w, double v_sq_third)
{
    double w_sq = w * w;
    double a = k[ROW_INDUCTANCE_SQ * n + j] * w_sq;
    a += k[ROW_RESISTANCE_SQ * n + j];
    double disc = a * v_sq_third;
    disc -= k[ROW_INDUCTANCE_FLUX_SQ * n + j] * (w_sq * w_sq);
    double current = sqrt(np_maximum(disc, 0.0));
    current -= k[ROW_RESISTANCE_FLUX * n + j] * w;
    current /= a;
    double limit = k[ROW_CURRENT_LIMIT * n + j];
    current = np_minimum(np_maximum(current, -limit), limit);
    double clip = k[ROW_SATURATION_CLIP * n + j];
    double torque = np_minimum(np_maximum(current, -clip), clip);
    torque *= k[ROW_SATURATING_GAIN * n + j];
    torque += k[ROW_LINEAR_GAIN * n + j] * current;
    return torque;
}

/* numpy's pairwise summation of a contiguous float64 array (8 accumulators, blocks of 128). */
static double
pairwise_sum(const double *a, Py_ssize_t n)
{
    if (n < 8) {
        double res = 0.0;
        for (Py_ssize_t i = 0; i < n; i++) {
            res += a[i];
        }
        return res;
    }
    if (n <= 128) {
        double r[8];
        Py_ssize_t i;
        memcpy(r, a, sizeof r);
        for (i = 8; i < n - (n % 8); i += 8) {
            for (int m = 0; m < 8; m++) {
                r[m] += a[i + m];
            }
        }
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) {
            res += a[i];
        }
        return res;
    }
    Py_ssize_t half = n / 2;
    half -= half % 8;
    return pairwise_sum(a, half) + pairwise_sum(a + half, n - half);
}

/* Data of a 1-D aligned, native, C-contiguous numpy array of n items of the given type
 * ('d' float64, '?' bool, 'q' int64), or NULL with TypeError if obj is not one. */
static void *
vector_data(PyObject *obj, Py_ssize_t n, char kind, int writable)
{
    if (PyArray_Check(obj)) {
        PyArrayObject *array = (PyArrayObject *)obj;
        int ok = PyArray_NDIM(array) == 1 && PyArray_DIM(array, 0) == n
                 && PyArray_CHKFLAGS(array, writable ? NPY_ARRAY_CARRAY : NPY_ARRAY_CARRAY_RO)
                 && PyArray_ISNOTSWAPPED(array);
        switch (kind) {
        case 'd':
            ok = ok && PyArray_TYPE(array) == NPY_DOUBLE;
            break;
        case '?':
            ok = ok && PyArray_TYPE(array) == NPY_BOOL;
            break;
        default:  /* 'q' */
            ok = ok && PyArray_ISSIGNED(array) && PyArray_ITEMSIZE(array) == 8;
            break;
        }
        if (ok) {
            return PyArray_DATA(array);
        }
    }
    PyErr_Format(PyExc_TypeError, "expected a%s 1-D contiguous numpy array of %zd items of kind "
                 "'%c'", writable ? " writable" : "", n, kind);
    return NULL;
}

/*
 * PD law, clip and eq. (4) for the n joints: writes the requested and applied torques, the
 * saturation flags (and adds them to steps unless NULL), returns the power drawn, W.
 * input: q, qd, q_des, qd_des, tau_ff, kp, kd.
 */
static double
clip_and_power(const double *k, Py_ssize_t n, const double *const input[7], int damping,
               double bus_voltage, double *tau_requested, double *tau_applied,
               npy_bool *saturated, int64_t *steps)
{
    const double *q = input[0], *qd = input[1], *q_des = input[2], *qd_des = input[3];
    const double *tau_ff = input[4], *kp = input[5], *kd = input[6];
    double mechanical[MAX_JOINTS], motoring[MAX_JOINTS];
    /* bus_voltage * bus_voltage / 3.0 as in _bounds: V^2 = (V_bus / sqrt 3)^2. */
    double v_sq_third = bus_voltage * bus_voltage / 3.0;

    for (Py_ssize_t j = 0; j < n; j++) {
        /* PD law, or pure damping: tau_ff + kp (q_des - q) + kd (qd_des - qd), or -kd qd. */
        double tau = damping ? -kd[j] * qd[j]
                             : tau_ff[j] + kp[j] * (q_des[j] - q[j]) + kd[j] * (qd_des[j] - qd[j]);
        /* Torque interval, eq. (1)-(3), both ends from one speed: lo(w) = -hi(-w). */
        double w = qd[j] * k[ROW_ELECTRICAL * n + j];
        double tau_max = upper_torque(k, n, j, w, v_sq_third);
        double tau_min = -upper_torque(k, n, j, -w, v_sq_third);
        /* ActuatorModel.clip: minimum(maximum(tau, lo), hi); a NaN stays NaN and is flagged. */
        double applied = np_minimum(np_maximum(tau, tau_min), tau_max);
        int outside = applied != tau;
        tau_requested[j] = tau;
        tau_applied[j] = applied;
        saturated[j] = (npy_bool)outside;
        if (steps != NULL) {
            steps[j] += outside;
        }
        /* Mechanical power p_j = qd_j tau_j of eq. (4), and its motoring part. */
        mechanical[j] = qd[j] * applied;
        motoring[j] = np_maximum(mechanical[j], 0.0);
    }
    /* Eq. (4), Battery.power_drawn: sum p / eta (p > 0) + sum p eta (p < 0)
     * = eta sum p + (1 / eta - eta) sum max(p, 0). */
    double efficiency = k[ROW_COUNT * n + BATTERY_EFFICIENCY];
    return efficiency * pairwise_sum(mechanical, n)
           + (1.0 / efficiency - efficiency) * pairwise_sum(motoring, n);
}

/*
 * Eq. (5), Battery.bus_state with v_init = full voltage: the larger root
 * V = (V_init + sqrt(V_init^2 - 4 P R_b)) / 2, clamped at the floor (then *floor_active = 1)
 * when it is below it or there is no root; net regeneration (P <= 0) gives V_init.
 */
static double
bus_state(const double *battery, double power, int *floor_active)
{
    double v_init = battery[BATTERY_FULL_VOLTAGE];
    double floor_voltage = battery[BATTERY_FLOOR_VOLTAGE];
    *floor_active = 1;
    if (v_init < floor_voltage) {
        return floor_voltage;
    }
    if (power <= 0.0) {
        *floor_active = 0;
        return v_init;
    }
    double disc = v_init * v_init - 4.0 * power * battery[BATTERY_RESISTANCE];
    if (disc < 0.0) {
        return floor_voltage;  /* more power than the pack can deliver */
    }
    double voltage = 0.5 * (v_init + sqrt(disc));
    if (voltage < floor_voltage) {
        return floor_voltage;
    }
    *floor_active = 0;
    return voltage;
}

static PyObject *
plugin_step(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    (void)module;
    if (nargs != ARG_COUNT) {
        PyErr_Format(PyExc_TypeError, "step() takes %d arguments (%zd given)", ARG_COUNT, nargs);
        return NULL;
    }
    int damping = PyObject_IsTrue(args[ARG_DAMPING]);
    if (damping < 0) {
        return NULL;
    }
    double bus_voltage = PyFloat_AsDouble(args[ARG_BUS_VOLTAGE]);
    if (bus_voltage == -1.0 && PyErr_Occurred()) {
        return NULL;
    }
    /* The joint count is the length of the first output; every argument is checked before
     * anything is written. */
    PyObject *first_output = args[ARG_TAU_REQUESTED];
    Py_ssize_t n = PyArray_Check(first_output) ? PyArray_SIZE((PyArrayObject *)first_output) : -1;
    if (n < 0 || n > MAX_JOINTS) {
        PyErr_Format(PyExc_TypeError, "tau_requested must be an array of at most %d items",
                     MAX_JOINTS);
        return NULL;
    }
    const double *k = vector_data(args[ARG_CONSTANTS], ROW_COUNT * n + BATTERY_COUNT, 'd', 0);
    if (k == NULL) {
        return NULL;
    }
    const double *input[7];
    for (int i = 0; i < 7; i++) {
        if ((input[i] = vector_data(args[ARG_Q + i], n, 'd', 0)) == NULL) {
            return NULL;
        }
    }
    double *tau_requested = vector_data(args[ARG_TAU_REQUESTED], n, 'd', 1);
    double *tau_applied = tau_requested ? vector_data(args[ARG_TAU_APPLIED], n, 'd', 1) : NULL;
    npy_bool *saturated = tau_applied ? vector_data(args[ARG_SATURATED], n, '?', 1) : NULL;
    if (saturated == NULL) {
        return NULL;
    }
    int64_t *steps = NULL;
    if (args[ARG_SATURATED_STEPS] != Py_None
        && (steps = vector_data(args[ARG_SATURATED_STEPS], n, 'q', 1)) == NULL) {
        return NULL;
    }

    double power = clip_and_power(k, n, input, damping, bus_voltage, tau_requested, tau_applied,
                                  saturated, steps);
    if (!isfinite(power)) {  /* as Battery.bus_state: a NaN must not become a bus voltage */
        PyObject *value = PyFloat_FromDouble(power);
        if (value != NULL) {
            PyErr_Format(PyExc_ValueError, "power must be finite, got %R", value);
            Py_DECREF(value);
        }
        return NULL;
    }
    int floor_active;
    double voltage = bus_state(k + ROW_COUNT * n, power, &floor_active);
    return Py_BuildValue("OOOddO", args[ARG_TAU_REQUESTED], args[ARG_TAU_APPLIED],
                         args[ARG_SATURATED], power, voltage, floor_active ? Py_True : Py_False);
}

static PyMethodDef methods[] = {
    {"step", (PyCFunction)(void (*)(void))plugin_step, METH_FASTCALL,
     "step(constants, q, qd, q_des, qd_des, tau_ff, kp, kd, damping, bus_voltage, "
     "tau_requested, tau_applied, saturated, saturated_steps) -> (tau_requested, tau_applied, "
     "saturated, power, bus_voltage, floor_active)\n\n"
     "One physics step of the actuator/battery plugin; see humanoid_actuators.plugin."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_plugin_fast",
    "Compiled per-physics-step actuator/battery plugin (PD, clip, eq. (1)-(5)).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__plugin_fast(void)
{
    import_array();
    PyObject *module = PyModule_Create(&module_def);
    if (module == NULL) {
        return NULL;
    }
    if (PyModule_AddIntConstant(module, "ABI_VERSION", ABI_VERSION) < 0
        || PyModule_AddIntConstant(module, "ROW_COUNT", ROW_COUNT) < 0
        || PyModule_AddIntConstant(module, "BATTERY_COUNT", BATTERY_COUNT) < 0) {
        Py_DECREF(module);
        return NULL;
    }
    return module;
}
