"""Battery voltage droop, eq. (4)-(5), with the 50 % floor.

Eq. (5) is the larger root of V_fin^2 - V_init V_fin + P R_b = 0, i.e. V_fin = V_init - I R_b with
P = V_fin I: the voltage at the terminals of a source V_init behind its impedance R_b delivering
power P. The discriminant V_init^2 - 4 P R_b is negative for P > V_init^2 / (4 R_b): no operating
point delivers that much power. The bus may never go below ``floor_fraction`` of the full voltage
(30 V of 60 V): when the discriminant is negative or V_fin falls below the floor, the bus is clamped
at the floor and ``BusState.floor_active`` is True. (For V_init = full voltage and a 50 % floor the
two conditions meet: V_fin = V_init / 2 exactly where the discriminant is zero.)

Power, eq. (4), per joint with mechanical power p_i = qd_i tau_i (tau_i the applied motor torque at
the joint, before friction, so friction losses are part of the mechanical power):

* motoring, p_i > 0: the bus supplies p_i / eta;
* braking, p_i < 0: only eta |p_i| comes back (copper losses are paid on the way back too);

the total is the sum over joints, so one joint's braking feeds another joint's motoring through the
shared bus. A negative total (net regeneration) does not raise the bus above V_init: it is taken as
absorbed (by a brake/clamp circuit or the battery at no-load voltage), and the bus is V_init.
Eq. (4) is the paper's: it ignores the copper loss at stall (qd = 0 with torque draws no power
here), so it underestimates the draw at low speed and high torque.

Stateless: ``bus_voltage(power)`` is eq. (5) for one power. A simulator computes the next step's
bus voltage from the previous step's power (a one-step lag, one physics step of 0.5-1 ms, far
shorter than the droop's time scale), which avoids solving torque limits and droop together.
"""

import math
import numbers
from typing import NamedTuple

import numpy as np

from .config import parse_config, read_config_file


class BusState(NamedTuple):
    """Bus voltage for a given power and whether the 50 % floor clamps it."""

    voltage: float
    floor_active: bool


class Battery:
    """The 60 V, 3 Ah pack: eq. (4) power and eq. (5) voltage droop with the 50 % floor."""

    def __init__(self, full_voltage, floor_fraction, internal_resistance, motor_efficiency):
        """Build from numbers (V, fraction of full voltage, ohm, eta in (0, 1])."""
        for name, value in (('full_voltage', full_voltage), ('floor_fraction', floor_fraction),
                            ('internal_resistance', internal_resistance),
                            ('motor_efficiency', motor_efficiency)):
            if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a positive number, got {value!r}')
        if floor_fraction > 1.0 or motor_efficiency > 1.0:
            raise ValueError('floor_fraction and motor_efficiency must be at most 1')
        self._full_voltage = float(full_voltage)
        self._floor_voltage = float(floor_fraction * full_voltage)
        self._internal_resistance = float(internal_resistance)
        self._efficiency = float(motor_efficiency)

    @classmethod
    def from_config(cls, config):
        """Build from the actuator configuration mapping (its ``battery`` and efficiency)."""
        parsed = parse_config(config)
        return cls(parsed.battery.full_voltage, parsed.battery.floor_fraction,
                   parsed.battery.internal_resistance, parsed.motor_efficiency)

    @classmethod
    def from_yaml(cls, path):
        """Build from a YAML file such as config/actuators.yaml."""
        return cls.from_config(read_config_file(path))

    @property
    def full_voltage(self):
        """No-load voltage of the full pack, V (the default V_init)."""
        return self._full_voltage

    @property
    def floor_voltage(self):
        """Lowest allowed bus voltage, V (50 % of full)."""
        return self._floor_voltage

    @property
    def internal_resistance(self):
        """Pack impedance R_b, ohm."""
        return self._internal_resistance

    @property
    def efficiency(self):
        """Motor efficiency eta of eq. (4)."""
        return self._efficiency

    def max_power(self, v_init=None):
        """Largest power eq. (5) can deliver, V_init^2 / (4 R_b), W."""
        voltage = self._full_voltage if v_init is None else float(v_init)
        return voltage * voltage / (4.0 * self._internal_resistance)

    def power_drawn(self, joint_velocity, tau_applied):
        """Electrical power P of eq. (4) drawn from the bus, W (negative: net regeneration).

        Sums over the last axis; a float for (16,) inputs, an array for batches.
        """
        mechanical = np.multiply(joint_velocity, tau_applied)
        # sum(p / eta for p > 0) + sum(p eta for p < 0) = eta sum(p) + (1/eta - eta) sum(p > 0).
        if mechanical.ndim == 1:
            net = float(mechanical.sum())
            motoring = float(np.maximum(mechanical, 0.0).sum())
        else:
            net = mechanical.sum(axis=-1)
            motoring = np.maximum(mechanical, 0.0).sum(axis=-1)
        efficiency = self._efficiency
        return efficiency * net + (1.0 / efficiency - efficiency) * motoring

    def bus_state(self, power, v_init=None):
        """BusState(voltage, floor_active) of eq. (5) for total power ``power`` (W).

        ``v_init`` is the no-load voltage (default: full). Regeneration (power <= 0) gives
        v_init; a v_init already below the floor gives the floor, active. A non-finite power
        raises ValueError (a NaN must not silently become a bus voltage).
        """
        if not math.isfinite(power):
            raise ValueError(f'power must be finite, got {power!r}')
        voltage_init = self._full_voltage if v_init is None else float(v_init)
        if voltage_init < self._floor_voltage:
            return BusState(self._floor_voltage, True)
        if power <= 0.0:
            return BusState(voltage_init, False)
        disc = voltage_init * voltage_init - 4.0 * power * self._internal_resistance
        if disc < 0.0:
            return BusState(self._floor_voltage, True)
        voltage = 0.5 * (voltage_init + math.sqrt(disc))
        if voltage < self._floor_voltage:
            return BusState(self._floor_voltage, True)
        return BusState(voltage, False)

    def bus_voltage(self, power, v_init=None):
        """Bus voltage V_fin of eq. (5) at total power ``power`` (W), clamped at the floor."""
        return self.bus_state(power, v_init).voltage

    def floor_active(self, power, v_init=None):
        """True if the floor clamps the bus at this power."""
        return self.bus_state(power, v_init).floor_active
