"""Touchdown timing in flight: the capture point a flip's impact will have, predicted mid-flight.

A back flip's landing stands or falls by where the impact leaves the CoM (docs/control_equations.md,
Flight): the ground's impulse acts at the feet, so the whole body's angular momentum about them,
L_c = L_G + (r_G - r_c) x m v_G, carries through the impact; once the landing has stopped the
turn it is the CoM moving at v = (L_c,y, -L_c,x) / (m h) at its height h over the feet, and the
linear inverted pendulum stops over xi = (r_G - r_c)_xy + v sqrt(h / g), from the feet's centre
(humanoid_description.centroidal: the run report measures it after the fact with the same
pendulum).

In flight L_G is conserved and the CoM ballistic, so xi can be predicted long before the
impact, from the present state and where the feet will be relative to the CoM when they meet
the ground. That offset is the plan's, at the plan time of the touchdown, but turned by the
body's attitude error: the legs follow the plan's joints in the body frame, and the flight's
foot placement correction (controller._flight) takes part of the error out at the hips.
``body_turn_share`` is that blend: 0 puts the feet at the plan's world offset (a perfect
correction), 1 at the plan's body-frame offset on the predicted attitude (no correction). The
attitude is the present one turned on by the plan's turn from here, scaled by the measured over
the planned momentum (the posture, and so the inertia, is the plan's).

``TouchdownTiming`` turns one prediction, averaged over a window early in the flight, into an
advance of the plan time: a flip predicted to land with its capture point further along the
turn than the target has too much turn (it would go on over); running the plan ahead opens the
tuck sooner, the larger inertia slows the turn and the feet reach out earlier. One short of
the target is delayed, by at most max_delay_s: the tuck is held longer and the body turns on
(config/wbic.yaml: with a plan whose heels were 0.08 m apart in the tuck, delays brought the
heels together; the back flip's plan keeps them 0.12 m apart).

``LandingHipOffset`` turns the same averaged prediction into an offset of both hip pitches,
ramped in over the rest of the flight: a flip predicted to land with its capture point short of
the target along the turn (its feet coming down too far ahead of the CoM, in the direction of
travel) swings the feet back under the CoM, one past it the other way (the platform back flip;
config/wbic.yaml). Both decide once (``PredictionWindow``) and then ramp at a bounded rate.
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from humanoid_description import centroidal
from humanoid_wbic.references import quat_xyzw_to_matrix

_UP = np.array([0.0, 0.0, 1.0])


def _finite_vector(value, size, name):
    value = np.asarray(value, dtype=float)
    if value.shape != (size,) or not np.all(np.isfinite(value)):
        raise ValueError(f'{name} must be {size} finite values, got {value!r}')
    return value


def _rotate_about(axis, angles, vectors):
    """Each vector (n, 3) turned by its angle (n,) about the unit axis (Rodrigues)."""
    cos, sin = np.cos(angles)[:, None], np.sin(angles)[:, None]
    return (vectors * cos + np.cross(axis, vectors) * sin
            + np.outer(vectors @ axis, axis) * (1.0 - cos))


@dataclass
class FlightGeometry:
    """The plan's flight on a fine time grid, for the touchdown prediction.

    times (n,): plan times from lift-off to touchdown; feet_offset (n, 3): the mean contact point
    minus the CoM, world; feet_offset_body (n, 3): the same in the plan's base frame; rotations
    (n, 3, 3): the plan's base orientation; turn_angle (n,): the plan's turn about turn_axis
    since lift-off; turn_momentum: the plan's flight momentum about turn_axis (kg m^2/s);
    ground_height: the touchdown contacts' mean height (m).
    """

    times: np.ndarray
    feet_offset: np.ndarray
    feet_offset_body: np.ndarray
    rotations: np.ndarray
    turn_angle: np.ndarray
    turn_axis: np.ndarray
    turn_momentum: float
    ground_height: float

    def index(self, plan_time):
        """Grid index (or indices) nearest to plan_time, clamped to the flight."""
        step = self.times[1] - self.times[0]
        return np.clip(np.round((np.asarray(plan_time) - self.times[0]) / step).astype(int),
                       0, len(self.times) - 1)


def flight_geometry(plan, turn, step=0.001):
    """FlightGeometry of a PlanData's flight and its FlightTurn; None without a turn."""
    if turn is None or not plan.touchdown_time > plan.liftoff_time:
        return None
    times = np.arange(plan.liftoff_time, plan.touchdown_time + 0.5 * step, step)
    samples = [plan.sample(t) for t in times]
    offset = np.array([s.contact_position.mean(axis=0) - s.com_position for s in samples])
    rotations = np.array([s.rotation for s in samples])
    body = np.einsum('nji,nj->ni', rotations, offset)
    rates = np.array([s.angular_velocity @ turn.axis for s in samples])
    angle = np.concatenate([[0.0], np.cumsum(rates[1:] * np.diff(times))])
    # The flight's momentum (conserved): the median of the samples, as the lift-off sample
    # may carry the last stance knot's.
    momentum = float(np.median([s.angular_momentum @ turn.axis for s in samples]))
    if not abs(momentum) > 1e-6:
        return None
    ground = float(plan.contact_position[-1, :, 2].mean())
    return FlightGeometry(times, offset, body, rotations, angle, np.asarray(turn.axis, float),
                          momentum, ground)


@dataclass
class TouchdownPrediction:
    """The predicted impact: time from now (s), the feet's offset from the CoM then (world,
    m) and the capture point xi from the feet's centre (xy, m)."""

    time_to_touchdown: float
    feet_offset: np.ndarray
    capture_point: np.ndarray

    def along_turn(self, axis):
        """xi along the turn: the horizontal direction more turn moves it (axis x up)."""
        direction = np.cross(axis, _UP)[:2]
        norm = np.linalg.norm(direction)
        return float(self.capture_point @ direction / norm) if norm > 1e-9 else 0.0


def impact_capture_point(feet_offset, com_velocity, angular_momentum, mass, gravity):
    """xi (xy, m from the feet's centre) of an impact with the feet at feet_offset from the CoM
    (world, m; below it), the CoM at com_velocity and the centroidal momentum angular_momentum
    (world): L_c = L_G + (r_G - r_c) x m v, v_capture = (L_c,y, -L_c,x) / (m h)
    (humanoid_description.centroidal, which the run report's measure shares)."""
    about_feet = centroidal.momentum_about_feet(angular_momentum, feet_offset,
                                                mass * com_velocity)
    return centroidal.impact_capture_point(about_feet, feet_offset, mass, gravity)


def predict_touchdown(geometry, plan_time, com, com_velocity, angular_momentum, base_quat,
                      mass, gravity, body_turn_share, horizon=0.6, step=0.001):
    """TouchdownPrediction if the plan runs on at the clock's rate from plan_time; None if the
    feet do not reach the ground within horizon (s).

    com, com_velocity, angular_momentum: the measured CoM (m), its velocity (m/s) and the
    centroidal angular momentum (kg m^2/s), world; base_quat: the base orientation (xyzw).
    """
    com = _finite_vector(com, 3, 'com')
    com_velocity = _finite_vector(com_velocity, 3, 'com_velocity')
    angular_momentum = _finite_vector(angular_momentum, 3, 'angular_momentum')
    if not 0.0 <= body_turn_share <= 1.0:
        raise ValueError(f'body_turn_share must be in [0, 1], got {body_turn_share}')
    ahead = np.arange(step, horizon + 0.5 * step, step)
    grid = geometry.index(plan_time + ahead)
    offset = geometry.feet_offset[grid]
    if body_turn_share > 0.0:
        axis = geometry.turn_axis
        now = int(geometry.index(plan_time))
        measured = quat_xyzw_to_matrix(_finite_vector(base_quat, 4, 'base_quat'))
        # The body's lead over the plan about the turn's axis now, and the turn it will add
        # beyond the plan's: the plan's turn from here times the momentum's ratio, less one.
        lead = float(pin.log3(measured @ geometry.rotations[now].T) @ axis)
        scale = float(angular_momentum @ axis) / geometry.turn_momentum
        extra = lead + (scale - 1.0) * (geometry.turn_angle[grid] - geometry.turn_angle[now])
        turned = _rotate_about(axis, extra, offset)
        offset = body_turn_share * turned + (1.0 - body_turn_share) * offset
    height = com[2] + com_velocity[2] * ahead - 0.5 * gravity * ahead ** 2
    down = np.flatnonzero(height + offset[:, 2] <= geometry.ground_height)
    if down.size == 0:
        return None
    first = down[0]
    time = float(ahead[first])
    velocity = com_velocity + np.array([0.0, 0.0, -gravity * time])
    feet = offset[first]
    return TouchdownPrediction(time, feet.copy(),
                               impact_capture_point(feet, velocity, angular_momentum, mass,
                                                    gravity))


@dataclass
class TimingSettings:
    """flight.touchdown_timing of config/wbic.yaml (see there for the numbers); it runs for
    the plans that carry touchdown_timing (references.FLIGHT_CORRECTIONS)."""

    decision_time_s: float    # after lift-off: the advance is set once, then
    window_s: float           # predictions over [decision - window, decision] are averaged
    target_m: float           # xi along the turn aimed at (m)
    gain_s_per_m: float       # advance (s) per m of predicted xi past the target
    max_advance_s: float
    advance_rate: float       # d(advance)/dt bound (s/s): the joint rates rise by at most it
    body_turn_share: float    # 0..1, see the module docstring
    max_delay_s: float = 0.0  # the largest delay (a negative advance) for a flip short of turn


@dataclass
class HipOffsetSettings:
    """flight.landing_hip_offset of config/wbic.yaml (see there for the numbers); it runs
    for the plans that carry landing_hip_offset (references.FLIGHT_CORRECTIONS)."""

    decision_time_s: float    # after lift-off: the offset is set once, then ramped in
    window_s: float           # predictions over [decision - window, decision] are averaged
    target_m: float           # xi along the turn aimed at (m)
    gain_rad_per_m: float     # hip pitch offset (rad) per m of predicted xi off the target
    max_offset_rad: float
    offset_rate: float        # rad/s: how fast the offset is ramped in


class PredictionWindow:
    """The mean of the predicted xi along the turn over [decision - window, decision] after
    lift-off: ``mean`` is None until the decision time, then fixed for the flight."""

    def __init__(self, decision_time_s, window_s):
        self.decision_time_s = float(decision_time_s)
        self.window_s = float(window_s)
        self.predictions = []
        self.mean = None

    def wants_prediction(self, time_in_flight):
        """True while the window is open (no decision yet)."""
        return self.mean is None and time_in_flight >= self.decision_time_s - self.window_s

    def add(self, time_in_flight, along_turn=None):
        """This tick's prediction (m, None if there was none); decides at the decision time."""
        if self.mean is not None:
            return
        if along_turn is not None and np.isfinite(along_turn):
            self.predictions.append(float(along_turn))
        if time_in_flight >= self.decision_time_s and self.predictions:
            self.mean = float(np.mean(self.predictions))


class _RampedDecision:
    """A value decided once from the window's mean, then moved to at a bounded rate.
    update() per tick returns (value, d(value)/dt)."""

    def __init__(self, decision_time_s, window_s, rate):
        self.window = PredictionWindow(decision_time_s, window_s)
        self.rate = float(rate)
        self.target = None
        self.value = 0.0
        self._stamp = None

    def wants_prediction(self, time_in_flight):
        return self.window.wants_prediction(time_in_flight)

    def _decide(self, mean):
        raise NotImplementedError

    def update(self, now, time_in_flight, along_turn=None):
        """One tick at sim time now; along_turn: this tick's predicted xi along the turn (m)
        while wants_prediction(), None if there was none."""
        dt = 0.0 if self._stamp is None else max(now - self._stamp, 0.0)
        self._stamp = now
        if self.target is None:
            self.window.add(time_in_flight, along_turn)
            if self.window.mean is not None:
                self.target = self._decide(self.window.mean)
        if self.target is None or dt <= 0.0:
            return self.value, 0.0
        step = self.rate * dt
        new = float(np.clip(self.target, self.value - step, self.value + step))
        rate = (new - self.value) / dt
        self.value = new
        return self.value, rate


class TouchdownTiming(_RampedDecision):
    """The plan-time advance of one flight: decided once from the averaged prediction, then
    ramped in. update() per tick returns (advance s, d(advance)/dt)."""

    def __init__(self, settings):
        super().__init__(settings.decision_time_s, settings.window_s, settings.advance_rate)
        self.settings = settings

    def _decide(self, mean):
        cfg = self.settings
        return float(np.clip(cfg.gain_s_per_m * (mean - cfg.target_m),
                             -cfg.max_delay_s, cfg.max_advance_s))

    @property
    def decided(self):
        """(mean xi along the turn, target advance) once decided, else None."""
        return None if self.target is None else (self.window.mean, self.target)


class LandingHipOffset(_RampedDecision):
    """The hips' pitch offset of one flight (rad, added to both hip pitch targets): decided
    once from the averaged prediction, then ramped in at offset_rate.

    A flip whose impact is predicted short of the target along the turn (the feet landing
    too far ahead of the CoM, in the direction of travel) swings the feet back under the
    CoM, and one past it the other way. sign: +1 if a positive hip pitch moves the feet
    along the turn at touchdown, -1 if against it (hip_offset_sign)."""

    def __init__(self, settings, sign):
        super().__init__(settings.decision_time_s, settings.window_s, settings.offset_rate)
        self.settings = settings
        self.sign = float(sign)

    def _decide(self, mean):
        cfg = self.settings
        return float(np.clip(self.sign * cfg.gain_rad_per_m * (mean - cfg.target_m),
                             -cfg.max_offset_rad, cfg.max_offset_rad))


def hip_offset_sign(geometry):
    """+1 / -1: whether a positive hip pitch (about the base's y axis) moves the feet along
    the turn's direction at the plan's touchdown attitude; 0 when the turn has no horizontal
    direction (a spin about the vertical) or the hips' pitch does not act along it."""
    direction = np.cross(geometry.turn_axis, _UP)
    norm = np.linalg.norm(direction)
    if norm < 1e-6:
        return 0
    base_x = geometry.rotations[-1][:, 0]
    # A positive pitch about the base's y axis swings a foot below the hip towards -x_base.
    along = -float(base_x @ direction) / norm
    return 0 if abs(along) < 0.5 else int(np.sign(along))
