"""Plain-array forms of the plan and the MPC solution, and their interpolation in time.

ROS-free: messages.py fills these from humanoid_msgs messages.
"""
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from humanoid_description.joints import NUM_CONTACTS, NUM_JOINTS

# The flight corrections a plan may carry (MotionPlan.flight_corrections; the motion library's
# humanoid_planner.motions.FLIGHT_CORRECTIONS), applied by controller._flight with the gains of
# config/wbic.yaml flight.*: the legs follow the plan by the angle turned; the plan time run
# ahead or held back by the predicted impact capture point; the hip pitches offset by it.
TURN_SYNC, TOUCHDOWN_TIMING, LANDING_HIP_OFFSET = ('turn_sync', 'touchdown_timing',
                                                   'landing_hip_offset')
FLIGHT_CORRECTIONS = (TURN_SYNC, TOUCHDOWN_TIMING, LANDING_HIP_OFFSET)


def _finite(array, name):
    array = np.asarray(array, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} has a non-finite entry')
    return array


def quat_xyzw_to_matrix(quat):
    quat = np.asarray(quat, dtype=float)
    norm = np.linalg.norm(quat)
    if not norm > 0.5:
        raise ValueError(f'quaternion {quat} is not a rotation')
    quat = quat / norm
    return pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()


def euler_zyx_to_matrix(rpy):
    """R = Rz(yaw) Ry(pitch) Rx(roll) (the MPC's convention, humanoid_mpc.rotation)."""
    return pin.rpy.rpyToMatrix(float(rpy[0]), float(rpy[1]), float(rpy[2]))


@dataclass
class PlanSample:
    rotation: np.ndarray            # 3x3 base orientation (world)
    angular_velocity: np.ndarray    # world
    joint_position: np.ndarray
    joint_velocity: np.ndarray
    com_position: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    angular_momentum: np.ndarray    # centroidal, world axes
    contact_position: np.ndarray    # (4, 3)
    contact_force: np.ndarray       # (4, 3)
    in_contact: np.ndarray          # (4,) bool
    angular_acceleration: np.ndarray = None   # world, of the interval (backward difference)
    joint_acceleration: np.ndarray = None


@dataclass
class PlanData:
    """A MotionPlan as arrays, knot-major. Times in s from the plan's start."""

    motion: str
    times: np.ndarray               # (K,)
    base_quat: np.ndarray           # (K, 4) xyzw
    base_angular_velocity: np.ndarray
    joint_position: np.ndarray      # (K, 16)
    joint_velocity: np.ndarray
    com_position: np.ndarray        # (K, 3)
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    angular_momentum: np.ndarray
    contact_position: np.ndarray    # (K, 4, 3)
    contact_force: np.ndarray
    in_contact: np.ndarray          # (K, 4) bool
    liftoff_time: float
    touchdown_time: float
    flight_joint_position: np.ndarray
    landing_joint_position: np.ndarray
    landing_base_quat: np.ndarray
    parameters: tuple = ()
    mode: str = ''
    stamp: float = 0.0
    flight_corrections: tuple = ()  # names of FLIGHT_CORRECTIONS the flight applies

    def __post_init__(self):
        self.flight_corrections = tuple(str(name) for name in self.flight_corrections)
        unknown = [name for name in self.flight_corrections if name not in FLIGHT_CORRECTIONS]
        if unknown:
            raise ValueError(f'plan flight_corrections: unknown {unknown}; the WBIC applies '
                             f'{FLIGHT_CORRECTIONS}')
        k = len(self.times)
        if k < 1:
            raise ValueError('plan has no knots')
        if np.any(np.diff(self.times) <= 0.0):
            raise ValueError('plan knot times are not increasing')
        shapes = {'base_quat': (k, 4), 'base_angular_velocity': (k, 3),
                  'joint_position': (k, NUM_JOINTS), 'joint_velocity': (k, NUM_JOINTS),
                  'com_position': (k, 3), 'com_velocity': (k, 3), 'com_acceleration': (k, 3),
                  'angular_momentum': (k, 3), 'contact_position': (k, NUM_CONTACTS, 3),
                  'contact_force': (k, NUM_CONTACTS, 3), 'flight_joint_position': (NUM_JOINTS,),
                  'landing_joint_position': (NUM_JOINTS,), 'landing_base_quat': (4,)}
        for name, shape in shapes.items():
            value = _finite(getattr(self, name), f'plan {name}')
            if value.shape != shape:
                raise ValueError(f'plan {name} has shape {value.shape}, expected {shape}')
            setattr(self, name, value)
        self.in_contact = np.asarray(self.in_contact, dtype=bool).reshape(k, NUM_CONTACTS)
        if not (np.isfinite(self.liftoff_time) and self.liftoff_time > 0.0):
            raise ValueError(f'plan lift-off time {self.liftoff_time} invalid')
        # The accelerations of the backward-Euler plan: knot k's over (t_{k-1}, t_k] (the
        # tasks' feed-forward; without it the body's PD lagged the spin's yaw twist ~1 knot).
        self.base_angular_acceleration = _backward_difference(self.base_angular_velocity,
                                                              self.times)
        self.joint_acceleration = _backward_difference(self.joint_velocity, self.times)

    def sample(self, t):
        """The plan at time t (s from its start), clamped at the ends.

        The plan is a backward-Euler discretisation: knot k's velocities, accelerations and
        forces act over (t_{k-1}, t_k] (q_k = q_{k-1} + dt qd_k). So positions (and the
        orientation, by normalised quaternion interpolation, and the momentum) are linear
        between knots, while velocities, accelerations, forces and contact flags are those of
        the knot that ends the interval. The CoM velocity is the exception: it ramps from
        knot to knot, v_{k-1} + a_k s, what the interval's constant force makes (the end
        knot's velocity led the physics by a_k (dt - s); the CoM task's damping turned that
        lead into a push, a spin left the ground 0.14 m/s too fast and flew 30 ms long).
        Interpolating the forces too would push on for half a knot after the planned lift-off
        (12.5 ms at 2 g: +0.25 m/s). In flight the planner integrates the CoM exactly
        (trapezoid on r, ballistic): there its reference is that path, r_{k-1} + rd_{k-1} s -
        g s^2 / 2 and rd_{k-1} - g s, s into the interval.
        """
        times = self.times
        if t <= times[0]:
            i, a = 0, 0.0
        elif t >= times[-1]:
            i, a = len(times) - 2, 1.0
            if len(times) == 1:
                i, a = 0, 0.0
        else:
            i = int(np.searchsorted(times, t, side='right') - 1)
            a = (t - times[i]) / (times[i + 1] - times[i])
        j = min(i + 1, len(times) - 1)
        end = j if a > 0.0 else i      # the knot whose interval holds t

        def lerp(x):
            return (1.0 - a) * x[i] + a * x[j]
        q0, q1 = self.base_quat[i], self.base_quat[j]
        if np.dot(q0, q1) < 0.0:
            q1 = -q1
        quat = (1.0 - a) * q0 + a * q1
        if self.in_contact[end].any() or end == i:
            com_position, com_velocity = lerp(self.com_position), lerp(self.com_velocity)
        else:
            elapsed = a * (times[j] - times[i])
            com_velocity = self.com_velocity[i] + self.com_acceleration[end] * elapsed
            com_position = (self.com_position[i] + self.com_velocity[i] * elapsed
                            + 0.5 * self.com_acceleration[end] * elapsed ** 2)
        return PlanSample(quat_xyzw_to_matrix(quat), self.base_angular_velocity[end].copy(),
                          lerp(self.joint_position), self.joint_velocity[end].copy(),
                          com_position, com_velocity,
                          self.com_acceleration[end].copy(), lerp(self.angular_momentum),
                          lerp(self.contact_position), self.contact_force[end].copy(),
                          self.in_contact[end].copy(),
                          self.base_angular_acceleration[end].copy(),
                          self.joint_acceleration[end].copy())


@dataclass
class FlightTurn:
    """The plan's body turn in flight about its mean flight rotation axis (world).

    angles[k]: the angle turned since lift-off at times[k] (lift-off to touchdown), the
    backward-Euler sum of the knots' rates about axis (q_k = q_{k-1} + dt w_k), increasing.
    """

    axis: np.ndarray
    times: np.ndarray
    angles: np.ndarray

    @property
    def total(self):
        return float(self.angles[-1])

    def time_at(self, angle):
        """The plan time (s) at which the plan has turned angle (rad) since lift-off."""
        return float(np.interp(angle, self.angles, self.times))

    def rate_at(self, time):
        """The plan's turn rate (rad/s) about axis at plan time (the knot ending the interval)."""
        index = int(np.clip(np.searchsorted(self.times, time, side='left'), 1,
                            len(self.times) - 1))
        return float((self.angles[index] - self.angles[index - 1])
                     / (self.times[index] - self.times[index - 1]))


def flight_turn(plan):
    """FlightTurn of a PlanData; None if its flight has under two knots, no turn, or a rate
    about the turn's axis that changes sign."""
    flight = np.flatnonzero((plan.times >= plan.liftoff_time - 1e-9)
                            & (plan.times <= plan.touchdown_time + 1e-9))
    if flight.size < 2:
        return None
    rates = plan.base_angular_velocity[flight[1:]]
    steps = np.diff(plan.times[flight])
    turn = (rates * steps[:, None]).sum(axis=0)
    norm = np.linalg.norm(turn)
    if not norm > 1e-9:
        return None
    axis = turn / norm
    angles = np.concatenate([[0.0], np.cumsum(steps * (rates @ axis))])
    # A plan whose rate about its own axis reverses is not a turn to follow by angle.
    if np.any(np.diff(angles) < -1e-9):
        return None
    return FlightTurn(axis, plan.times[flight].copy(), angles)


def _backward_difference(values, times):
    """(x_k - x_{k-1}) / (t_k - t_{k-1}) per knot; zero at knot 0 (the plan starts at rest)."""
    out = np.zeros_like(values)
    if len(times) > 1:
        out[1:] = np.diff(values, axis=0) / np.diff(times)[:, None]
    return out


@dataclass
class MpcData:
    """A landing MPC solution: forces (N, 4, 3) per step, predicted states (N+1, 12) with
    x = [roll pitch yaw, p, ω (world), ṗ]."""

    stamp: float
    dt: float
    contact_mask: np.ndarray
    contact_force: np.ndarray
    predicted_state: np.ndarray
    success: bool = True

    def __post_init__(self):
        self.contact_force = _finite(self.contact_force, 'MPC contact_force').reshape(-1, 4, 3)
        n = self.contact_force.shape[0]
        self.predicted_state = _finite(self.predicted_state, 'MPC predicted_state')
        self.predicted_state = self.predicted_state.reshape(-1, 12)
        if n < 1 or self.predicted_state.shape[0] != n + 1:
            raise ValueError(f'MPC solution: {n} force steps, {self.predicted_state.shape[0]} '
                             'states (need N >= 1 and N + 1)')
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f'MPC dt {self.dt} invalid')
        self.contact_mask = np.asarray(self.contact_mask, dtype=bool).reshape(4)

    def predicted(self, age):
        """Predicted state at 'age' s after the solution's stamp (linear between steps)."""
        x = np.clip(age / self.dt, 0.0, self.predicted_state.shape[0] - 1.0)
        i = min(int(x), self.predicted_state.shape[0] - 2)
        a = x - i
        return (1.0 - a) * self.predicted_state[i] + a * self.predicted_state[i + 1]
