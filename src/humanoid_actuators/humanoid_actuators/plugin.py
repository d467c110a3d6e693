"""The per-physics-step actuator/battery plugin: PD law, torque clip, eq. (4) power, eq. (5) bus.

``ActuatorPlugin.step`` does at once what a simulator does at every physics step with
``ActuatorModel.clip``, ``Battery.power_drawn`` and ``Battery.bus_state``: in one call of the
compiled extension ``_plugin_fast`` (built from ``_plugin_fast.c`` by scripts/setup.sh), which
reproduces the numpy model operation by operation (bitwise equal results), or, if the extension
cannot be loaded, with those numpy methods (one warning is logged). The numpy path is also taken
for a call whose arrays are not (16,) float64 C-contiguous arrays (e.g. lists or integer arrays),
and always when ``use_compiled=False`` or the environment sets HUMANOID_ACTUATOR_PLUGIN=numpy.

The model's constants are copied once, at construction; the output arrays are allocated once and
overwritten by every call (copy them to keep a step's values).
"""

import logging
import os

import numpy as np

try:
    from . import _plugin_fast
except ImportError as error:  # not built (no compiler) or built for another Python
    _plugin_fast = None
    _IMPORT_ERROR = str(error)
else:
    _IMPORT_ERROR = None

# Must match ABI_VERSION in _plugin_fast.c (a stale build is not used).
_ABI_VERSION = 1
# Order of the constant rows in _plugin_fast.c (enum row), then the battery scalars.
_ROWS = ('electrical_per_joint', 'inductance_sq', 'resistance_sq', 'inductance_flux_sq',
         'resistance_flux', 'current_limit', 'saturation_clip', 'linear_gain', 'saturating_gain')
ENV_VARIABLE = 'HUMANOID_ACTUATOR_PLUGIN'

_logger = logging.getLogger(__name__)
_warned = False


def compiled_step():
    """The extension's step function, or None (with the reason logged once) if unusable."""
    global _warned
    reason = None
    if _plugin_fast is None:
        reason = f'is not importable ({_IMPORT_ERROR})'
    elif (getattr(_plugin_fast, 'ABI_VERSION', None) != _ABI_VERSION
          or getattr(_plugin_fast, 'ROW_COUNT', None) != len(_ROWS)):
        reason = 'is a stale build (ABI version mismatch)'
    if reason is None:
        return _plugin_fast.step
    if not _warned:
        _warned = True
        _logger.warning('humanoid_actuators._plugin_fast %s: the actuator plugin uses the slower '
                        'numpy path; run scripts/setup.sh to build it', reason)
    return None


class ActuatorPlugin:
    """PD law + clip + power + bus voltage of the 16 joints, one compiled call per physics step."""

    def __init__(self, actuator_model, battery, use_compiled=None):
        """Copy the constants of ``actuator_model`` (ActuatorModel) and ``battery`` (Battery).

        ``use_compiled``: None (default) uses the extension unless $HUMANOID_ACTUATOR_PLUGIN is
        'numpy'; False forces the numpy path; True requires the extension (RuntimeError if it
        cannot be loaded).
        """
        self._model = actuator_model
        self._battery = battery
        if use_compiled is None:
            use_compiled = os.environ.get(ENV_VARIABLE, '').strip().lower() != 'numpy'
            self._step = compiled_step() if use_compiled else None
        elif use_compiled:
            self._step = compiled_step()
            if self._step is None:
                raise RuntimeError('humanoid_actuators._plugin_fast is not available')
        else:
            self._step = None
        constants = actuator_model.bounds_constants
        count = len(actuator_model.joint_names)
        self._constants = np.ascontiguousarray(np.concatenate(
            [np.asarray(constants[name], dtype=float) for name in _ROWS]
            + [[battery.full_voltage, battery.floor_voltage, battery.internal_resistance,
                battery.efficiency]]))
        self._constants.flags.writeable = False
        self._tau_requested = np.zeros(count)
        self._tau_applied = np.zeros(count)
        self._saturated = np.zeros(count, dtype=bool)

    @property
    def compiled(self):
        """True if steps run in the compiled extension (False: the numpy path)."""
        return self._step is not None

    def step(self, q, qd, q_des, qd_des, tau_ff, kp, kd, damping, bus_voltage,
             saturated_steps=None):
        """One physics step; returns (tau_requested, tau_applied, saturated, power, bus_voltage,
        floor_active).

        Joint arrays (16,), joint order: positions ``q``, velocities ``qd``, the command
        ``q_des``, ``qd_des``, ``tau_ff``, ``kp``, ``kd``. The requested torque is tau_ff + kp
        (q_des - q) + kd (qd_des - qd), or -kd qd if ``damping``; it is clipped to the interval
        of ``ActuatorModel.torque_limits(qd, bus_voltage)`` (``saturated``: True where it was
        outside). ``power`` is eq. (4) of the applied torques and ``bus_voltage``,
        ``floor_active`` the bus of eq. (5) at that power (for the next step). ``saturated_steps``
        (int64 (16,)), if given, is incremented where saturated. The three arrays returned are
        this plugin's buffers, overwritten by the next call. ValueError if the power is not
        finite (as ``Battery.bus_state``).
        """
        if self._step is not None:
            try:
                return self._step(self._constants, q, qd, q_des, qd_des, tau_ff, kp, kd,
                                  damping, bus_voltage, self._tau_requested, self._tau_applied,
                                  self._saturated, saturated_steps)
            except TypeError:
                pass  # an argument the extension does not take; numpy takes it (nothing written)
        return self._step_numpy(q, qd, q_des, qd_des, tau_ff, kp, kd, damping, bus_voltage,
                                saturated_steps)

    def _step_numpy(self, q, qd, q_des, qd_des, tau_ff, kp, kd, damping, bus_voltage,
                    saturated_steps):
        """``step`` with the numpy model (the reference the extension reproduces)."""
        qd = np.asarray(qd, dtype=float)
        kd = np.asarray(kd, dtype=float)
        if damping:
            tau = -kd * qd
        else:
            tau = (np.asarray(tau_ff, dtype=float)
                   + np.asarray(kp, dtype=float) * (np.asarray(q_des, dtype=float) - q)
                   + kd * (np.asarray(qd_des, dtype=float) - qd))
        applied, saturated = self._model.clip(tau, qd, bus_voltage)
        self._tau_requested[:] = tau
        self._tau_applied[:] = applied
        self._saturated[:] = saturated
        if saturated_steps is not None:
            saturated_steps += saturated
        power = self._battery.power_drawn(qd, applied)
        state = self._battery.bus_state(power)
        return (self._tau_requested, self._tau_applied, self._saturated, power, state.voltage,
                state.floor_active)
