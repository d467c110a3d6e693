"""Torque limits of the 16 joint actuators: motor eq. (1)-(3), gearbox, belt; vectorised.

Motor model (per module, motor side; every array of this module is per joint, JOINT_NAMES order)
------------------------------------------------------------------------------------------------
* Torque, eq. (1): tau_motor = 3/2 p lambda i_q with i_d = 0 (no field weakening). 3/2 p lambda is
  the torque constant k_t of the amplitude-invariant Park transform.
* Magnetic saturation (U10 only): the measured torque-current curve of Fig. 4 bends at about 31 N m
  at the module output. Above the saturation current i_sat the incremental torque constant drops to
  ``saturated_slope_ratio`` x k_t (piecewise linear, odd in i_q):

      tau(i) = k_t (r i + (1 - r) clip(i, -i_sat, i_sat)).

  How this reconciles Table II's 33.6 N m with "saturates near 31 N m": 31 N m is where the curve
  stops being linear; the curve keeps rising, more slowly, to 33.6 N m at the driver current limit
  (40 A). So 33.6 N m is the module's maximum torque (what the tables and the tests check as "max
  torque"), and the test of saturation checks that the linear region ends at 31 N m (3 %) and that
  the slope above it is well below k_t. The U12 has no saturation: it reaches the gearbox limit
  (68 N m) while still linear, as the paper says.
* Current limit: |i_q| <= min(driver current limit, current at which tau(i) = gearbox limit), so the
  gearbox limit is folded into a current limit once, at build time.
* Voltage limit: steady-state dq voltages with i_d = 0 and L_d = L_q = L, electrical speed
  w_e = p * omega_motor:

      v_q = R i_q + w_e lambda,   v_d = -w_e L i_q,   |v|^2 = v_q^2 + v_d^2 <= (V_bus / sqrt 3)^2.

  V_bus / sqrt 3 is the largest phase-voltage amplitude space-vector modulation makes from the DC
  bus without over-modulating (the line-to-line amplitude equals V_bus); with the amplitude-
  invariant transform |v_dq| is that phase amplitude. Expanding gives a quadratic in i_q,

      (R^2 + w_e^2 L^2) i^2 + 2 R w_e lambda i + (w_e^2 lambda^2 - V^2) <= 0,

  solved in closed form: i = (-R w_e lambda +- sqrt(V^2 (R^2 + w_e^2 L^2) - w_e^4 L^2 lambda^2))
  / a with a = R^2 + w_e^2 L^2. If the discriminant is negative (far above the no-load speed,
  where even the best current cannot meet the limit), both bounds collapse to the vertex
  -R w_e lambda / a, the current with the least voltage. The interval is then intersected with
  the current limit; clipping both ends keeps lo <= hi, and if the voltage interval lies entirely
  outside the current limit (extreme overspeed) the interval collapses to the nearest limit.
* Relation to the paper's eq. (2): V_s^2 = (R i_s)^2 + (w_e)^2 ((L_q i_q)^2 + (lambda + L_d i_d)^2)
  adds the magnitudes of the resistive and the speed voltages. With i_d = 0 the exact |v|^2 above
  is V_s^2 + 2 R w_e lambda i_q: eq. (2) drops the cross term, which makes it symmetric in i_q. The
  exact form keeps the sign coupling between current and back-EMF: when motoring (i_q w_e > 0) the
  resistive drop adds to the back-EMF and less current fits; when braking it opposes it and more
  fits. Both forms give the same stall current V/R and the same no-load speed (w_e lambda = V), but
  with the exact form the torque interval is asymmetric, and braking torque stays available at
  and beyond the no-load speed.
  Above the no-load speed the interval excludes zero: without field weakening the back-EMF drives
  a braking current the driver cannot cancel, so the joint is braked whatever the command.
* Belt stage (knee 2:1, ankle/elbow 1.555:1): joint torque x belt, joint speed / belt, reflected
  inertia and viscous damping x belt^2, Coulomb friction x belt.

What the limits include: ``torque_limits`` and ``clip`` bound the electromagnetic torque mapped to
the joint (gear ratio x motor torque). Friction and damping are *not* in them; they are a separate
torque, ``friction_torque(joint_velocity)``, that the simulator adds to the clipped torque. The
battery's bus voltage enters as an argument (see battery.py for eq. (4)-(5)).
"""

import math
from dataclasses import dataclass

import numpy as np

from .config import ActuatorConfig, parse_config, read_config_file

SQRT3 = math.sqrt(3.0)
# Grid used once per call of linear_torque_speed_limits to find the conservative slope.
_LINEAR_FIT_SAMPLES = 4001
# The slope is reduced by this fraction below the grid minimum so that the line stays inside the
# exact curve between grid points too.
_LINEAR_FIT_MARGIN = 2e-3
# Grid and fan of candidate slopes of the braking line (only used if braking torque falls off).
_BRAKING_FIT_SAMPLES = 1001
_BRAKING_FIT_SLOPES = 65


def _frozen(values):
    """A float64 array that cannot be written to (the model is immutable once built)."""
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


@dataclass(frozen=True)
class LinearTorqueSpeedLimits:
    """Linear approximation of each joint's torque-speed curve, for the planner.

    For joint j, with torque tau and joint velocity qd (joint side, N m and rad/s), the linear model
    allows the intersection of three bands (six linear inequalities):

        |tau| <= peak_torque[j]                                    (current / gearbox limit)
        |tau + slope[j] qd| <= intercept[j]                        (motoring, back-EMF)
        |tau - braking_slope[j] qd| <= braking_intercept[j]        (braking)

    The motoring band is tau <= intercept - slope qd when moving towards positive qd and tau >=
    -intercept - slope qd towards negative qd: a line from zero torque at the no-load speed
    (``intercept = slope * no_load_speed``) up to the peak torque at ``knee_speed``, with the
    steepest slope that keeps it inside the exact curve. The braking band is the same idea for
    torque against the motion; with the default constants braking torque is at its peak up to the
    no-load speed, so ``braking_slope`` is 0 and ``braking_intercept`` equals the peak (a repeat of
    the first band). For |qd| <= no-load speed at ``bus_voltage`` the linear interval is contained
    in the exact interval of ``ActuatorModel.torque_limits``; above it, it is not meant to be used.
    """

    joint_names: tuple
    bus_voltage: float
    peak_torque: np.ndarray
    slope: np.ndarray
    intercept: np.ndarray
    braking_slope: np.ndarray
    braking_intercept: np.ndarray
    no_load_speed: np.ndarray
    knee_speed: np.ndarray

    def interval(self, joint_velocity):
        """(tau_min, tau_max) the linear model allows at ``joint_velocity`` (..., 16)."""
        velocity = np.asarray(joint_velocity, dtype=float)
        motoring = self.slope * velocity
        braking = self.braking_slope * velocity
        tau_max = np.minimum(np.minimum(self.peak_torque, self.intercept - motoring),
                             self.braking_intercept + braking)
        tau_min = np.maximum(np.maximum(-self.peak_torque, -self.intercept - motoring),
                             -self.braking_intercept + braking)
        return tau_min, tau_max

    def as_inequalities(self):
        """The six inequalities per joint as ``coefficients[j] @ (tau_j, qd_j) <= bounds[j]``.

        Returns ``coefficients`` of shape (16, 6, 2) and ``bounds`` of shape (16, 6); the rows
        are tau <= peak, -tau <= peak, tau + slope qd <= intercept, -tau - slope qd <= intercept,
        tau - braking_slope qd <= braking_intercept, -tau + braking_slope qd <= braking_intercept.
        """
        ones = np.ones(len(self.joint_names))
        tau_coefficient = np.stack([ones, -ones, ones, -ones, ones, -ones], axis=1)
        velocity_coefficient = np.stack(
            [0.0 * ones, 0.0 * ones, self.slope, -self.slope, -self.braking_slope,
             self.braking_slope], axis=1)
        coefficients = np.stack([tau_coefficient, velocity_coefficient], axis=2)
        bounds = np.stack([self.peak_torque, self.peak_torque, self.intercept, self.intercept,
                           self.braking_intercept, self.braking_intercept], axis=1)
        return coefficients, bounds


class ActuatorModel:
    """Motor, gearbox and belt of all 16 joints, vectorised over the joints (JOINT_NAMES order).

    Build with ``from_yaml(path)``, ``from_config(mapping)`` or ``load_default_model()``; the
    configuration is validated then and the model is immutable afterwards. Every per-joint input
    is an array of shape (16,) or, for batches (e.g. a whole trajectory), (..., 16); a bus voltage
    is a float or an array broadcastable against it (e.g. shape (N, 1) for N samples).
    """

    def __init__(self, config):
        """Build from a validated ``ActuatorConfig`` (see ``from_config`` for a raw mapping)."""
        if not isinstance(config, ActuatorConfig):
            raise TypeError('ActuatorModel() takes an ActuatorConfig; use '
                            'ActuatorModel.from_config() for a mapping or from_yaml() for a file')
        self._config = config
        joints = config.joints
        modules = [config.modules[joint.module] for joint in joints]
        belt = np.array([joint.belt_ratio for joint in joints])
        module_ratio = np.array([m.gear_ratio for m in modules])
        gear = module_ratio * belt
        pole_pairs = np.array([m.pole_pairs for m in modules], dtype=float)
        flux = np.array([m.flux_linkage for m in modules])
        resistance = np.array([m.phase_resistance for m in modules])
        inductance = np.array([m.inductance for m in modules])
        driver_limit = np.array([m.current_limit for m in modules])
        saturates = np.array([m.saturation_current is not None for m in modules])
        saturation_current = np.array(
            [m.saturation_current if m.saturation_current is not None else math.inf
             for m in modules])
        slope_ratio = np.where(saturates, [m.saturated_slope_ratio for m in modules], 1.0)
        gearbox_limit = np.array([m.gearbox_torque_limit for m in modules]) * belt

        torque_constant = 1.5 * pole_pairs * flux * gear  # joint N m per motor A, linear region
        # Current at which the (saturating) torque curve reaches the gearbox limit; the linear
        # end stands in for the gearbox limit of a module that never saturates (no inf - inf).
        linear_end = torque_constant * saturation_current
        beyond_linear = saturates & (gearbox_limit > linear_end)
        linear_end_finite = np.where(saturates, linear_end, gearbox_limit)
        gearbox_current = np.where(
            beyond_linear,
            np.where(saturates, saturation_current, 0.0)
            + (gearbox_limit - linear_end_finite) / (torque_constant * slope_ratio),
            gearbox_limit / torque_constant)
        current_limit = np.minimum(driver_limit, gearbox_current)

        self._joint_names = tuple(joint.name for joint in joints)
        self._module_names = tuple(joint.module for joint in joints)
        self._gear_ratio = _frozen(gear)
        self._belt_ratio = _frozen(belt)
        self._torque_constant = _frozen(torque_constant)
        self._current_limit = _frozen(current_limit)
        self._gearbox_torque_limit = _frozen(gearbox_limit)
        self._saturation_torque = _frozen(np.where(saturates, linear_end, math.inf))
        self._reflected_inertia = _frozen(
            np.array([m.output_inertia for m in modules]) * belt ** 2)
        self._damping = _frozen(np.array([m.damping for m in modules]) * belt ** 2)
        self._friction = _frozen(np.array([m.coulomb_friction for m in modules]) * belt)
        self._coulomb_velocity_scale = config.coulomb_velocity_scale
        self._nominal_bus_voltage = config.battery.full_voltage

        # Hot-path constants on the doubled joint axis of _bounds (lower half for -qd, upper for
        # +qd), so that no operation there broadcasts.
        count = len(joints)
        self._count = count

        def doubled(values, lower_sign=1.0):
            return _frozen(np.concatenate((lower_sign * values, values)))

        linear_gain = torque_constant * slope_ratio
        saturating_gain = torque_constant * (1.0 - slope_ratio)
        # A module without saturation has saturating_gain 0; its clip bound only has to be finite.
        saturation_clip = np.minimum(saturation_current, current_limit)
        doubled_index = np.concatenate((np.arange(count), np.arange(count)))
        doubled_index.flags.writeable = False
        self._doubled_index = doubled_index
        self._signed_electrical_per_joint = doubled(pole_pairs * gear, -1.0)
        self._inductance_sq = doubled(inductance ** 2)
        self._resistance_sq = doubled(resistance ** 2)
        self._inductance_flux_sq = doubled((inductance * flux) ** 2)
        self._resistance_flux = doubled(resistance * flux)
        self._zeros = doubled(np.zeros(count))
        self._current_limit2 = doubled(current_limit)
        self._neg_current_limit = doubled(-current_limit)
        self._saturation_clip2 = doubled(saturation_clip)
        self._neg_saturation_clip = doubled(-saturation_clip)
        self._signed_linear_gain = doubled(linear_gain, -1.0)
        self._signed_saturating_gain = doubled(saturating_gain, -1.0)
        # Per joint, for the non-hot-path methods.
        self._electrical_per_joint = _frozen(pole_pairs * gear)  # w_e per joint rad/s
        self._flux = _frozen(flux)
        self._resistance = _frozen(resistance)
        self._inductance = _frozen(inductance)
        self._linear_gain = _frozen(linear_gain)
        self._saturating_gain = _frozen(saturating_gain)
        self._saturation_clip = _frozen(saturation_clip)
        self._peak_torque = _frozen(self.electromagnetic_torque(current_limit))
        self._nominal_linear_limits = self.linear_torque_speed_limits(self._nominal_bus_voltage)

    @classmethod
    def from_config(cls, config):
        """Build from a configuration mapping (the parsed YAML); ValueError names a bad key."""
        return cls(parse_config(config))

    @classmethod
    def from_yaml(cls, path):
        """Build from a YAML file such as config/actuators.yaml."""
        return cls.from_config(read_config_file(path))

    # ---- per-joint constants -------------------------------------------------------------

    @property
    def config(self):
        """The validated ActuatorConfig the model was built from."""
        return self._config

    @property
    def joint_names(self):
        """Joint names, JOINT_NAMES order (the order of every array)."""
        return self._joint_names

    @property
    def module_names(self):
        """Module ('U10', 'U12') driving each joint."""
        return self._module_names

    @property
    def gear_ratio(self):
        """Total reduction motor to joint (module x belt), e.g. 12 for the knee."""
        return self._gear_ratio

    @property
    def belt_ratio(self):
        """Belt reduction after the module (1 for joints without a belt)."""
        return self._belt_ratio

    @property
    def reflected_inertia(self):
        """Rotor/gear (armature) inertia at the joint, kg m^2: Table II output inertia x belt^2."""
        return self._reflected_inertia

    @property
    def damping(self):
        """Viscous damping at the joint, N m s/rad (module value x belt^2)."""
        return self._damping

    @property
    def friction(self):
        """Coulomb friction magnitude at the joint, N m (module value x belt)."""
        return self._friction

    @property
    def nominal_bus_voltage(self):
        """Bus voltage of the full battery, V (60)."""
        return self._nominal_bus_voltage

    @property
    def torque_constant(self):
        """Joint torque per motor q-axis ampere in the linear region: 3/2 p lambda x gear."""
        return self._torque_constant

    @property
    def current_limit(self):
        """Largest |i_q|, A: the driver limit or the current reaching the gearbox limit."""
        return self._current_limit

    @property
    def gearbox_torque_limit(self):
        """Gearbox torque limit mapped to the joint, N m."""
        return self._gearbox_torque_limit

    @property
    def saturation_torque(self):
        """Joint torque where the torque-current curve stops being linear (inf: never)."""
        return self._saturation_torque

    @property
    def peak_torque(self):
        """Largest joint torque magnitude at low speed (current and gearbox limited), N m."""
        return self._peak_torque

    @property
    def bounds_constants(self):
        """The per-joint constants of the torque interval, for a compiled re-implementation.

        A dict of read-only (16,) arrays, exactly those ``torque_limits`` computes with (the
        upper-bound half of its doubled arrays; the lower bound is the odd mirror, lo(qd) =
        -hi(-qd)): ``electrical_per_joint`` (p x gear), ``inductance_sq`` (L^2),
        ``resistance_sq`` (R^2), ``inductance_flux_sq`` ((L lambda)^2), ``resistance_flux``
        (R lambda), ``current_limit``, ``saturation_clip`` (min(i_sat, current limit)),
        ``linear_gain`` (k_t r) and ``saturating_gain`` (k_t (1 - r)).
        """
        upper = slice(self._count, None)
        return {
            'electrical_per_joint': self._signed_electrical_per_joint[upper],
            'inductance_sq': self._inductance_sq[upper],
            'resistance_sq': self._resistance_sq[upper],
            'inductance_flux_sq': self._inductance_flux_sq[upper],
            'resistance_flux': self._resistance_flux[upper],
            'current_limit': self._current_limit2[upper],
            'saturation_clip': self._saturation_clip2[upper],
            'linear_gain': self._signed_linear_gain[upper],
            'saturating_gain': self._signed_saturating_gain[upper],
        }

    # ---- the model -----------------------------------------------------------------------

    def electromagnetic_torque(self, q_current):
        """Joint torque of a motor q-axis current, eq. (1) with saturation; no limits applied."""
        current = np.asarray(q_current, dtype=float)
        saturated_part = np.minimum(np.maximum(current, -self._saturation_clip),
                                    self._saturation_clip)
        return self._linear_gain * current + self._saturating_gain * saturated_part

    def _bounds(self, joint_velocity, bus_voltage):
        """Upper-root current and signed torque bounds on the doubled joint axis, each (..., 32).

        Uses lo(qd) = -hi(-qd) (the model is odd): entries 16..31 are the upper bounds at qd,
        entries 0..15 the upper bounds at -qd, whose torques the signed gains turn into the lower
        bounds at qd. So one sequence of ~20 numpy operations on (32,) arrays, all with array
        operands and no broadcasting (the cheap case in numpy), gives both ends.
        """
        # (-w_e, +w_e), electrical rad/s; not in place, so integer input works too.
        velocity = np.asarray(joint_velocity)
        # Plain indexing of a 1-D array is several times cheaper than with an ellipsis.
        if velocity.ndim == 1:
            speed = velocity[self._doubled_index] * self._signed_electrical_per_joint
        else:
            speed = velocity[..., self._doubled_index] * self._signed_electrical_per_joint
        speed_sq = speed * speed
        quad = self._inductance_sq * speed_sq  # a = R^2 + w_e^2 L^2
        quad += self._resistance_sq
        disc = quad * (bus_voltage * bus_voltage / 3.0)  # V_max^2 a - w_e^4 L^2 lambda^2
        disc -= self._inductance_flux_sq * (speed_sq * speed_sq)
        current = np.sqrt(np.maximum(disc, self._zeros))
        current -= self._resistance_flux * speed  # upper root (-R w_e lambda + sqrt(disc)) / a
        current /= quad
        current = np.minimum(np.maximum(current, self._neg_current_limit), self._current_limit2)
        torque = np.minimum(np.maximum(current, self._neg_saturation_clip),
                            self._saturation_clip2)
        torque *= self._signed_saturating_gain
        torque += self._signed_linear_gain * current
        return current, torque

    def current_limits(self, joint_velocity, bus_voltage):
        """(i_min, i_max): the q-axis motor current interval allowed by voltage and current limits.

        ``joint_velocity`` in rad/s at the joint, ``bus_voltage`` in V.
        """
        current, _ = self._bounds(joint_velocity, bus_voltage)
        count = self._count
        return -current[..., :count], current[..., count:]

    def torque_limits(self, joint_velocity, bus_voltage):
        """(tau_min, tau_max) joint torque interval the actuators can produce, N m.

        Includes the voltage limit at ``bus_voltage`` (back-EMF), the driver current limit, the
        U10 saturation and the gearbox limit; excludes friction and damping (see module doc).
        tau_min <= tau_max always. Cost: a fixed ~20 numpy operations, no Python loop.
        """
        _, torque = self._bounds(joint_velocity, bus_voltage)
        count = self._count
        return torque[..., :count], torque[..., count:]

    def clip(self, tau_command, joint_velocity, bus_voltage):
        """Clip commanded joint torques to ``torque_limits``.

        Returns (tau_applied, saturated): the clipped torques and a bool array, True where the
        command was outside the interval (a NaN command stays NaN and is flagged).
        """
        tau_min, tau_max = self.torque_limits(joint_velocity, bus_voltage)
        tau_applied = np.minimum(np.maximum(tau_command, tau_min), tau_max)
        return tau_applied, tau_applied != tau_command

    def friction_torque(self, joint_velocity):
        """Friction torque acting on the joints, N m: -(damping qd + friction tanh(qd / v_s)).

        Add it to the clipped motor torque. tanh smooths the Coulomb sign over
        ``coulomb_velocity_scale_rad_s``; a simulator with implicit joint friction (e.g. MuJoCo's
        ``damping``/``frictionloss``) may use ``damping``/``friction`` directly instead.
        """
        velocity = np.asarray(joint_velocity, dtype=float)
        return -(self._damping * velocity
                 + self._friction * np.tanh(velocity / self._coulomb_velocity_scale))

    def stator_voltage(self, q_current, joint_velocity):
        """|v_dq| the motor needs for q-axis current ``q_current`` at ``joint_velocity``, V.

        The exact steady-state dq form used for the limits (i_d = 0).
        """
        speed = np.multiply(joint_velocity, self._electrical_per_joint)
        current = np.asarray(q_current, dtype=float)
        v_q = self._resistance * current + speed * self._flux
        v_d = -speed * self._inductance * current
        return np.hypot(v_q, v_d)

    def stator_voltage_eq2(self, q_current, joint_velocity):
        """The paper's eq. (2)-(3) with i_d = 0 (magnitude form; no cross term), V."""
        speed = np.multiply(joint_velocity, self._electrical_per_joint)
        current = np.asarray(q_current, dtype=float)
        return np.sqrt((self._resistance * current) ** 2
                       + speed ** 2 * ((self._inductance * current) ** 2 + self._flux ** 2))

    def no_load_speed(self, bus_voltage=None):
        """Joint speed where the producible motoring torque reaches zero, rad/s.

        Back-EMF equals the phase-voltage limit: w_e lambda = V_bus / sqrt 3.
        """
        voltage = self._nominal_bus_voltage if bus_voltage is None else bus_voltage
        return (voltage / SQRT3) / (self._flux * self._electrical_per_joint)

    def knee_speed(self, bus_voltage=None):
        """Joint speed where the flat (current-limited) part of the curve ends, rad/s.

        The speed at which the upper voltage-limited current equals ``current_limit``: the
        positive root of (lambda^2 + L^2 I^2) w^2 + 2 R I lambda w + R^2 I^2 - V^2 = 0
        (0 when R I >= V, i.e. no flat part).
        """
        voltage = self._nominal_bus_voltage if bus_voltage is None else bus_voltage
        phase_voltage_sq = voltage * voltage / 3.0
        current = self._current_limit
        lead = self._flux ** 2 + (self._inductance * current) ** 2
        half_linear = self._resistance * current * self._flux
        constant = (self._resistance * current) ** 2 - phase_voltage_sq
        root = np.sqrt(np.maximum(half_linear ** 2 - lead * constant, 0.0))
        speed = np.maximum((root - half_linear) / lead, 0.0)
        return speed / self._electrical_per_joint

    def linear_torque_speed_limits(self, bus_voltage=None):
        """LinearTorqueSpeedLimits at ``bus_voltage`` (default: nominal), for the planner.

        Motoring: the line runs from zero torque at the no-load speed with the steepest slope that
        keeps it below the exact curve between the knee and the no-load speed. Braking: if the
        exact braking torque falls below the peak before the no-load speed (not with the default
        constants), a line fitted as in ``_fit_braking_line``. Both are found on dense grids and
        then moved inwards by a small margin, so the linear interval lies inside the exact one
        for |qd| <= no-load speed.
        """
        voltage = float(self._nominal_bus_voltage if bus_voltage is None else bus_voltage)
        no_load = self.no_load_speed(voltage)
        knee = self.knee_speed(voltage)
        # The exact torque at standstill: the peak unless the bus is too low for the peak current.
        peak = self.torque_limits(self._zeros[:self._count], voltage)[1]

        # Motoring: samples from the knee up to (not including) the no-load speed, (samples, 16).
        fraction = np.linspace(0.0, 1.0, _LINEAR_FIT_SAMPLES)[:-1, None]
        speeds = knee + (no_load - knee) * fraction
        _, tau_max = self.torque_limits(speeds, voltage)
        ratio = np.min(tau_max / (no_load - speeds), axis=0)
        slope = np.maximum(ratio * (1.0 - _LINEAR_FIT_MARGIN), 0.0)
        intercept = slope * no_load
        safe_slope = np.where(slope > 0.0, slope, 1.0)
        knee_linear = np.where(slope > 0.0, np.maximum(no_load - peak / safe_slope, 0.0), 0.0)

        braking_slope, braking_intercept = self._fit_braking_line(voltage, no_load, peak)
        return LinearTorqueSpeedLimits(
            joint_names=self._joint_names,
            bus_voltage=voltage,
            peak_torque=_frozen(peak),
            slope=_frozen(slope),
            intercept=_frozen(intercept),
            braking_slope=_frozen(braking_slope),
            braking_intercept=_frozen(braking_intercept),
            no_load_speed=_frozen(no_load),
            knee_speed=_frozen(knee_linear),
        )

    def _fit_braking_line(self, voltage, no_load, peak):
        """(braking_slope, braking_intercept) of LinearTorqueSpeedLimits (see there).

        Braking at positive speed is the lower bound. Where it stays at -peak up to the no-load
        speed, the band is |tau| <= peak (slope 0). Elsewhere, for each of a fan of slopes the
        line is raised just enough to lie above the exact lower bound on a grid, and the slope
        whose line gives away the least torque is kept; that works for a convex as well as a
        concave curve.
        """
        speeds = no_load * np.linspace(0.0, 1.0, _BRAKING_FIT_SAMPLES)[:, None]
        tau_min, _ = self.torque_limits(speeds, voltage)
        departed = tau_min > -peak * (1.0 - 1e-9)
        falls_off = departed.any(axis=0)
        if not falls_off.any():
            return np.zeros(self._count), peak.copy()
        # Steepest useful slope: from the last sample still at -peak through the worst sample.
        anchor_index = np.maximum(np.argmax(departed, axis=0) - 1, 0)
        anchor = speeds[anchor_index, np.arange(self._count)]
        beyond = speeds > anchor
        steepest = np.max(np.where(beyond, (tau_min + peak)
                                   / np.where(beyond, speeds - anchor, 1.0), 0.0), axis=0)
        slopes = np.linspace(0.0, 1.0, _BRAKING_FIT_SLOPES)[:, None] * steepest  # (K, 16)
        # Line offset + slope qd above tau_min at every sample that has left -peak.
        excess = np.where(departed, tau_min - slopes[:, None, :] * speeds, -np.inf)
        offset = excess.max(axis=1) + _LINEAR_FIT_MARGIN * peak
        line = np.maximum(offset[:, None, :] + slopes[:, None, :] * speeds, -peak)
        best = np.argmin((line - tau_min).sum(axis=1), axis=0)
        columns = np.arange(self._count)
        braking_slope = np.where(falls_off, slopes[best, columns], 0.0)
        braking_intercept = np.where(falls_off, -offset[best, columns], peak)
        return braking_slope, braking_intercept

    def linear_limit_interval(self, joint_velocity):
        """(tau_min, tau_max) of the linear model at the nominal bus (LinearTorqueSpeedLimits)."""
        return self._nominal_linear_limits.interval(joint_velocity)
