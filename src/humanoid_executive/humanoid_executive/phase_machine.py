"""The contact-phase state machine (docs/control_equations.md), ROS-free: pure transitions.

    STAND ──execute──► TAKEOFF ──all 4 contacts open, or lift-off time passed and no
                                 contact force──► FLIGHT
    FLIGHT ──full contact (or >= 2 points touched, the first landing_partial_s ago)──► LANDING
    LANDING ──settled (slow for settle_time_s)──► STAND
    any ──torso down / non-foot contact──► FALLEN          any ──missing input──► DAMPING

Choices where the paper is silent (all parameters of ``PhaseMachineConfig``):

* Touchdown: the paper waits for full contact. A heel that lands late would then leave the
  robot in FLIGHT (joint PD only) while it is already on the ground, so LANDING also starts
  once at least ``landing_min_contacts`` (2) points have touched, the first of them
  ``landing_partial_s`` (4 ms, 2 ticks) ago. A point that touched counts although its
  sensor opened again: on impact toes and heels chatter. The wait is short because every
  tick of it is a tick of the impact on the flight's joint PD, before the landing MPC's first
  solution (which comes a few ticks after LANDING begins) can act (phase_manager.yaml).
* Touchdown is not accepted in the first ``touchdown_earliest_fraction`` (0.5) of the planned
  flight: a foot dragging off the ground last touches again for a few ms after lift-off.
* Lift-off before the plan's lift-off time needs the four sensors open for
  ``liftoff_confirm_s`` (10 ms, 5 ticks); the flight then starts when they opened. In a flip's
  last push the feet can bounce off the ground for 4-8 ms while the plan still pushes: taken
  as the lift-off, the flight's joint PD cut the push 14 ms early and a perturbed front flip
  left with 7.8 of its 8.7 kg m^2/s (scripts/dev/closed_loop.py, --perturb --seed 6).
* Lift-off that does not happen (still in contact ``liftoff_late_s`` after the plan's lift-off
  time): back to STAND, the motion is ABORTED.
* Cancel: in STAND or TAKEOFF (feet on the ground) straight to STAND; in FLIGHT or LANDING the
  landing goes on (the only safe thing in the air) and the motion ends as CANCELED in STAND.
* FALLEN and DAMPING are terminal until ``reset``.
* Missing inputs move to DAMPING with the reason: state older than ``stale_state_s`` (20 ms of
  sim time) or not finite; no MPC solution in LANDING for ``mpc_timeout_s``; no touchdown by
  ``flight_timeout_s`` after the plan's touchdown time; (no plan is refused at ``execute``).

Each switch is a ``Transition`` (phase, previous, cause, time), returned by ``step`` and the
request methods, and kept in ``history``.
"""
from dataclasses import dataclass, field

import numpy as np

from humanoid_description.parameters import yaml_parameters
from humanoid_description.phases import (DAMPING, FALLEN, FLIGHT, LANDING, PHASE_NAMES,
                                         STAND, TAKEOFF, TERMINAL)

_FILE = yaml_parameters('phase_manager.yaml', 'phase_manager_node')

# Motion outcomes (ExecuteMotion.action).
STOOD, OUT_FALLEN, ABORTED, PLAN_FAILED, CANCELED, OUT_DAMPING = (
    'STOOD', 'FALLEN', 'ABORTED', 'PLAN_FAILED', 'CANCELED', 'DAMPING')


@dataclass
class PhaseMachineConfig:
    """Thresholds of the machine (s, m, rad, m/s, rad/s); the values (and why each) are
    config/phase_manager.yaml's, their one source."""

    stale_state_s: float = float(_FILE['stale_state_s'])
    liftoff_late_s: float = float(_FILE['liftoff_late_s'])
    liftoff_early_s: float = float(_FILE['liftoff_early_s'])
    liftoff_confirm_s: float = float(_FILE['liftoff_confirm_s'])
    liftoff_force_n: float = float(_FILE['liftoff_force_n'])
    flight_timeout_s: float = float(_FILE['flight_timeout_s'])
    touchdown_earliest_fraction: float = float(_FILE['touchdown_earliest_fraction'])
    landing_min_contacts: int = int(_FILE['landing_min_contacts'])
    landing_partial_s: float = float(_FILE['landing_partial_s'])
    mpc_timeout_s: float = float(_FILE['mpc_timeout_s'])
    settle_time_s: float = float(_FILE['settle_time_s'])
    settle_linear_speed: float = float(_FILE['settle_linear_speed'])
    settle_angular_speed: float = float(_FILE['settle_angular_speed'])
    landing_time_limit_s: float = float(_FILE['landing_time_limit_s'])
    fallen_tilt_rad: float = float(_FILE['fallen_tilt_rad'])
    fallen_height_m: float = float(_FILE['fallen_height_m'])

    def __post_init__(self):
        for name, value in self.__dict__.items():
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be finite and > 0, not {value}')
        if not 1 <= self.landing_min_contacts <= 4:
            raise ValueError('landing_min_contacts must be in 1..4')


@dataclass
class PhaseInputs:
    """What the machine looks at each step (one RobotState, or a timer tick with no state).

    time: present sim time (s). state_time: stamp of the latest RobotState (None = never).
    contacts: four foot-contact flags (left_toe, left_heel, right_toe, right_heel).
    torso_up_z: z component of the torso's up axis (R[2, 2]): 1 upright, 0 on its side.
    base_height: base z above the start surface (m). linear_speed, angular_speed: base speed.
    non_foot_contact: a body other than a foot touches the world or the other leg.
    mpc_time: stamp of the latest successful MPC solution (None = none).
    normal_forces: the four touch-sensor normal forces (N).
    """

    time: float
    state_time: float = None
    contacts: tuple = (True, True, True, True)
    torso_up_z: float = 1.0
    base_height: float = 0.6
    linear_speed: float = 0.0
    angular_speed: float = 0.0
    non_foot_contact: bool = False
    non_foot_bodies: tuple = ()
    mpc_time: float = None
    normal_forces: tuple = (0.0, 0.0, 0.0, 0.0)


@dataclass
class Transition:
    phase: int
    previous: int
    cause: str
    time: float

    @property
    def name(self):
        return PHASE_NAMES[self.phase]


@dataclass
class MotionRecord:
    """The motion being executed: name, plan timing (s from the take-off start), outcome."""

    name: str
    liftoff_time: float
    touchdown_time: float
    start_time: float = None
    liftoff_at: float = None
    touchdown_at: float = None
    settle_at: float = None
    outcome: str = None
    message: str = ''
    cancel_requested: bool = False


@dataclass
class PhaseMachine:
    config: PhaseMachineConfig = field(default_factory=PhaseMachineConfig)
    phase: int = STAND
    phase_start: float = 0.0
    cause: str = 'start'
    motion: MotionRecord = None
    history: list = field(default_factory=list)

    def __post_init__(self):
        self._first_touch = None       # first touch of the flight that can count as touchdown
        self._touched = set()          # contact points that have touched since
        self._settled_since = None
        self._open_since = None

    # ----- requests -----
    def execute(self, name, liftoff_time, touchdown_time, time):
        """Start a motion (STAND -> TAKEOFF). Returns (Transition or None, refusal reason)."""
        if self.phase != STAND:
            return None, f'cannot start {name!r} in {PHASE_NAMES[self.phase]}'
        if not (np.isfinite(liftoff_time) and liftoff_time > 0.0
                and np.isfinite(touchdown_time) and touchdown_time >= liftoff_time):
            return None, (f'plan timing invalid (lift-off {liftoff_time}, touchdown '
                          f'{touchdown_time})')
        self.motion = MotionRecord(name, float(liftoff_time), float(touchdown_time),
                                   start_time=time)
        return self._switch(TAKEOFF, f'execute {name}', time), ''

    def cancel(self, time):
        """Cancel the motion; returns the Transition if the phase changed now."""
        if self.motion is None or self.motion.outcome is not None:
            return None
        self.motion.cancel_requested = True
        if self.phase == TAKEOFF:
            self._finish(CANCELED, 'canceled before lift-off')
            return self._switch(STAND, 'cancel: back to stand', time)
        return None     # FLIGHT / LANDING: land first, then CANCELED in STAND

    def fail(self, reason, time):
        """An external failure (no plan, dead node, bad input): DAMPING with the reason."""
        if self.phase == DAMPING:
            return None
        self._finish(OUT_DAMPING, reason)
        return self._switch(DAMPING, reason, time)

    def reset(self, time, cause='reset'):
        """Leave FALLEN / DAMPING (after a sim reset) or abort anything: back to STAND."""
        if self.motion is not None and self.motion.outcome is None:
            self._finish(ABORTED, cause)
        return self._switch(STAND, cause, time)

    # ----- the transitions -----
    def step(self, inputs):
        """Advance on one set of inputs; returns the Transition or None."""
        cfg, t = self.config, inputs.time
        if self.phase in TERMINAL:
            return None
        reason = self._missing_input(inputs)
        if reason:
            return self.fail(reason, t)
        reason = self._fallen(inputs)
        if reason:
            self._finish(OUT_FALLEN, reason)
            return self._switch(FALLEN, reason, t)
        contacts = tuple(bool(c) for c in inputs.contacts)
        in_phase = t - self.phase_start
        if self.phase == TAKEOFF:
            motion = self.motion
            # Open sensors count as lift-off only near the planned lift-off: earlier in the
            # stance the plan may unload the feet (the crouch drops the body at nearly 1 g).
            # Before the planned lift-off they must stay open liftoff_confirm_s: the feet of a
            # flip's last push can bounce off for a few ms while the plan still pushes.
            # The opening counts from the window's start at the earliest: sensors open since
            # the crouch must not date the flight back into it.
            window_start = self.phase_start + motion.liftoff_time - cfg.liftoff_early_s
            all_open = not any(contacts)
            if not all_open:
                self._open_since = None
            elif self._open_since is None:
                self._open_since = t
            if all_open and t >= window_start:
                self._open_since = max(self._open_since, window_start)
            if all_open and t >= window_start and (
                    in_phase >= motion.liftoff_time
                    or t - self._open_since >= cfg.liftoff_confirm_s - 1e-9):
                # The flight began when the sensors opened (its clock: the WBIC's flight plan).
                motion.liftoff_at = self._open_since
                return self._switch(FLIGHT, 'all four contact sensors open', self._open_since)
            if (in_phase >= motion.liftoff_time
                    and sum(inputs.normal_forces) < cfg.liftoff_force_n):
                # A foot dragging off the ground last (lateral jump) keeps a sensor closed
                # with a few newtons: that is not support.
                motion.liftoff_at = t
                return self._switch(FLIGHT, f'lift-off time passed, total contact force '
                                            f'< {cfg.liftoff_force_n:.0f} N', t)
            if in_phase >= motion.liftoff_time + cfg.liftoff_late_s:
                self._finish(ABORTED, f'no lift-off {cfg.liftoff_late_s:.2f} s after the '
                                      f'planned {motion.liftoff_time:.3f} s')
                return self._switch(STAND, 'lift-off did not happen', t)
            return None
        if self.phase == FLIGHT:
            return self._step_flight(contacts, t)
        if self.phase == LANDING:
            return self._step_landing(inputs, contacts, t, in_phase)
        self._track_stillness(inputs, contacts, t)
        return None

    def _track_stillness(self, inputs, contacts, t):
        # Since when the robot is still (four contacts, the settle speeds): LANDING settles on
        # it, STAND's take-off waits for it.
        cfg = self.config
        if (all(contacts) and inputs.linear_speed < cfg.settle_linear_speed
                and inputs.angular_speed < cfg.settle_angular_speed):
            if self._settled_since is None:
                self._settled_since = t
        else:
            self._settled_since = None

    def standing_still(self, time, duration=None):
        """True in STAND once the robot has stood still (four contacts, the settle speeds)
        for ``duration`` s (default settle_time_s) up to sim time ``time``: a motion planned
        from rest must start from rest, not while the robot settles after the sim's start."""
        duration = self.config.settle_time_s if duration is None else duration
        return (self.phase == STAND and self._settled_since is not None
                and time - self._settled_since >= duration - 1e-9)

    def _step_flight(self, contacts, t):
        cfg, motion = self.config, self.motion
        planned_flight = motion.touchdown_time - motion.liftoff_time
        if t - motion.liftoff_at < cfg.touchdown_earliest_fraction * planned_flight:
            # A foot that drags off the ground last (lateral jump) closes its sensor again
            # for a few ms right after lift-off: that is not a touchdown.
            count = 0
        else:
            count = sum(contacts)
        if count == 4:
            return self._touchdown(t, 'full contact')
        if count:
            # Points that have touched stay counted: an impact makes toes and heels chatter
            # (a back flip's toes closed and opened every few ms for 66 ms, two never closed
            # together for 20 ms, and the robot stood on the ground under flight joint PD).
            self._touched.update(i for i, closed in enumerate(contacts) if closed)
            if self._first_touch is None:
                self._first_touch = t
        touched = len(self._touched)
        if (touched >= cfg.landing_min_contacts
                and t - self._first_touch >= cfg.landing_partial_s - 1e-9):
            return self._touchdown(t, f'{touched} contacts touched, the first at least '
                                      f'{cfg.landing_partial_s:.3f} s ago')
        flight_end = motion.start_time + motion.touchdown_time + cfg.flight_timeout_s
        if t > flight_end:
            return self.fail(f'no touchdown {cfg.flight_timeout_s:.2f} s after the planned '
                             f'touchdown', t)
        return None

    def _touchdown(self, t, cause):
        self.motion.touchdown_at = t
        self._settled_since = None
        return self._switch(LANDING, cause, t)

    def _step_landing(self, inputs, contacts, t, in_phase):
        cfg = self.config
        if in_phase > cfg.mpc_timeout_s and (inputs.mpc_time is None
                                             or t - inputs.mpc_time > cfg.mpc_timeout_s):
            last = 'none' if inputs.mpc_time is None else f'{inputs.mpc_time:.3f} s'
            return self.fail(f'no MPC solution for {cfg.mpc_timeout_s:.2f} s in landing '
                             f'(last heard: {last})', t)
        self._track_stillness(inputs, contacts, t)
        if (self._settled_since is not None
                and t - self._settled_since >= cfg.settle_time_s - 1e-9):
            self.motion.settle_at = t
            if self.motion.cancel_requested:
                self._finish(CANCELED, 'canceled; landed and stood')
            else:
                self._finish(STOOD, '')
            return self._switch(STAND, f'settled (slow for {cfg.settle_time_s:.2f} s)', t)
        if in_phase > cfg.landing_time_limit_s:
            self._finish(ABORTED, f'not settled within {cfg.landing_time_limit_s:.1f} s')
            return self._switch(STAND, 'landing time limit: standing', t)
        return None

    def _missing_input(self, inputs):
        cfg, t = self.config, inputs.time
        if inputs.state_time is None:
            return 'no robot state'
        age = t - inputs.state_time
        if age > cfg.stale_state_s:
            return (f'stale robot state: {1e3 * age:.1f} ms old '
                    f'(limit {1e3 * cfg.stale_state_s:.0f} ms)')
        values = (inputs.torso_up_z, inputs.base_height, inputs.linear_speed,
                  inputs.angular_speed, *inputs.normal_forces)
        if not np.all(np.isfinite(values)):
            return 'non-finite robot state'
        return ''

    def _fallen(self, inputs):
        cfg = self.config
        if inputs.non_foot_contact:
            bodies = ', '.join(inputs.non_foot_bodies) or 'a non-foot body'
            return f'non-foot contact ({bodies})'
        if self.phase in (FLIGHT,):
            return ''     # flips turn the torso over in the air by design
        if inputs.torso_up_z < np.cos(cfg.fallen_tilt_rad) and self.phase != TAKEOFF:
            tilt = np.degrees(np.arccos(np.clip(inputs.torso_up_z, -1.0, 1.0)))
            return f'torso tilted {tilt:.0f} deg'
        if inputs.base_height < cfg.fallen_height_m:
            return f'torso down: base {inputs.base_height:.2f} m high'
        return ''

    def _finish(self, outcome, message):
        if self.motion is not None and self.motion.outcome is None:
            self.motion.outcome = outcome
            self.motion.message = message

    def _switch(self, phase, cause, time):
        transition = Transition(phase, self.phase, cause, time)
        self.phase, self.phase_start, self.cause = phase, time, cause
        self._first_touch = None
        self._touched = set()
        self._settled_since = None
        self._open_since = None
        self.history.append(transition)
        return transition

    @property
    def phase_name(self):
        return PHASE_NAMES[self.phase]
