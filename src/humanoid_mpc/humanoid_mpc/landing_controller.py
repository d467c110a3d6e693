"""The landing controller without ROS: the MPC solved on a stream of robot states.

`LandingController.on_state(state)` does what the MPC node does with every /robot_state: from
the first state of LANDING it latches the touchdown set-point (LandingReference) and the lumped
inertia of the touchdown posture, then solves the lumped-mass MPC at the first state whose
stamp reaches each 1/rate_hz boundary of sim time. The node (mpc_node.py) adds the parameters,
the topics and the staleness check; an in-process closed loop (scripts/dev/closed_loop.py) uses
this class directly. States are humanoid_msgs RobotState messages (plain Python objects).
"""
import dataclasses
import math

import numpy as np
import pinocchio as pin

from humanoid_description.joints import CONTACT_NAMES, NUM_JOINTS
from humanoid_description.poses import stand_com_height
from humanoid_mpc.config import MpcConfig
from humanoid_mpc.landing_qp import LandingMpc, NoContactError
from humanoid_mpc.reference import LandingReference
from humanoid_mpc.rotation import rotation_to_euler_zyx


def stamp_seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


class LumpedMassEstimator:
    """RobotState -> lumped-mass state x = [Theta, p, omega, p_dot] and the contact points."""

    def __init__(self, model):
        self.model = model
        self.data = model.createData()
        self.contact_frames = [model.getFrameId(name) for name in CONTACT_NAMES]

    @property
    def mass(self):
        return float(sum(i.mass for i in self.model.inertias))

    def configuration(self, state):
        """Pinocchio q and v (local base velocity) of a RobotState; ValueError if not finite."""
        joints_q = np.asarray(state.joint_position, dtype=float)
        joints_v = np.asarray(state.joint_velocity, dtype=float)
        if joints_q.shape != (NUM_JOINTS,) or joints_v.shape != (NUM_JOINTS,):
            raise ValueError(f'state has {joints_q.size} joint positions, expected {NUM_JOINTS}')
        pose, twist = state.base_pose, state.base_twist
        position = np.array([pose.position.x, pose.position.y, pose.position.z])
        quat = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z,
                         pose.orientation.w])
        linear = np.array([twist.linear.x, twist.linear.y, twist.linear.z])
        angular = np.array([twist.angular.x, twist.angular.y, twist.angular.z])
        values = np.concatenate([joints_q, joints_v, position, quat, linear, angular])
        if not np.all(np.isfinite(values)):
            raise ValueError('state holds NaN or inf')
        norm = np.linalg.norm(quat)
        if not 0.5 < norm < 1.5:
            raise ValueError(f'base quaternion norm {norm:.3f} is not a rotation')
        quat /= norm
        rotation = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).matrix()
        q = np.concatenate([position, quat, joints_q])
        v = np.concatenate([rotation.T @ linear, rotation.T @ angular, joints_v])
        return q, v, rotation, angular

    def estimate(self, state, near_euler=None):
        """(x (12,), contacts (4, 3), base rotation (3, 3)) of a RobotState.

        Theta is the base's attitude, but omega the robot's average angular velocity
        I_G^-1 L_G (the composite inertia and the centroidal angular momentum, world): the
        lumped body's momentum I omega is then the robot's, which the ground's forces change.
        The base's own rate is not: at a flip's touchdown the legs swing relative to the
        torso, whose rate (-8.8..-10.8 rad/s off the platform) was 21-41 % above the average,
        and the MPC braked that surplus spin with shear along the flip's travel (on one
        platform landing the impact's solve asked -98 N of shear, with the average -32 N),
        which carries the CoM on towards the heels. Closed loop, seeds 0-25 at phase / MPC
        delay 1 / 2 ticks and 0-10 at 2 / 8: platform back flip 19/37 -> 23/37,
        back flip 32 -> 33, front flip 36 -> 36; the jumps unchanged (spin, forward, lateral,
        table, vertical: seeds 0-3 at both delays, 39 of 40, the same failure as before).
        """
        q, v, rotation, _ = self.configuration(state)
        # One pass: ccrba's forward kinematics give the frames, the CoM and h_G = (m v_G, L_G).
        data = self.data
        pin.ccrba(self.model, data, q, v)
        pin.updateFramePlacements(self.model, data)
        omega_world = np.linalg.solve(data.Ig.inertia, data.hg.angular)
        com_velocity = data.hg.linear / data.Ig.mass
        contacts = np.array([data.oMf[f].translation for f in self.contact_frames])
        euler = rotation_to_euler_zyx(rotation, near=near_euler)
        x = np.concatenate([euler, data.com[0], omega_world, com_velocity])
        return x, contacts, rotation

    def body_inertia(self, state):
        """Composite rigid-body inertia about the CoM, in the base frame, at this posture."""
        q, v, rotation, _ = self.configuration(state)
        pin.ccrba(self.model, self.data, q, v)
        inertia_world = self.data.Ig.inertia  # centroidal frame: world-aligned axes
        return rotation.T @ inertia_world @ rotation


@dataclasses.dataclass
class LandingStep:
    """What one state did: a solution (or None), why not, and the contact mask used."""
    solution: object = None
    mask: np.ndarray = None
    note: str = ''
    started: str = ''        # set on the state that latched the touchdown set-point


class LandingController:
    """Touchdown set-point latch + MPC solve schedule on the sim clock (Section III-B).

    full_contact_landing: plan on all four contact points once LANDING began (the paper starts
    the landing controller on full contact); the sensors' flags then only gate the start.
    """

    def __init__(self, config, model, full_contact_landing=True):
        if not isinstance(config, MpcConfig):
            raise TypeError('config must be an MpcConfig')
        self.config = config
        self.estimator = LumpedMassEstimator(model)
        # The landing set-point's highest CoM over the feet (reference.py).
        self.stand_com_height = stand_com_height(model)
        self.full_contact_landing = bool(full_contact_landing)
        self.landing_tilt = None       # (roll, pitch) of the plan's landing posture
        self.landing_yaw = None        # and its yaw
        self.mpc = None                # the MPC of the landing under way
        self._spare_mpc = None         # the next landing's, built ahead (_spare_landing_mpc)
        self.reference = None
        self.next_solve_time = None
        self.last_solve_call = None    # stamp of the last call of the MPC's solve
        self.last_euler = None
        self._spare_landing_mpc()

    def set_landing_orientation(self, orientation):
        """The plan's landing orientation (geometry_msgs Quaternion) for the set-point; None
        forgets it. ValueError (and forgotten) if it is not a rotation."""
        self.landing_tilt = self.landing_yaw = None
        if orientation is not None:
            roll, pitch, yaw = landing_euler_of(orientation)
            self.landing_tilt, self.landing_yaw = (roll, pitch), yaw

    def restart(self):
        """Forget the touchdown set-point: the next state latches a new one. Also builds the
        next landing's MPC if none of this config is ready (the node restarts in take-off and
        flight too, so the build is done before the touchdown)."""
        self.reference = None
        self.next_solve_time = None
        self.last_solve_call = None
        self._spare_landing_mpc()

    def _spare_landing_mpc(self):
        """A LandingMpc of the current config that has not solved yet, built if need be.

        Building one (OSQP's setup and interface) takes ~10 ms, 2-3x a warm solve: done at the
        touchdown it delayed the landing's first solution, the one for the impact, to
        ~16-24 ms (in the graph, with the DDS hop, 7-24 ms after the state it was solved on).
        """
        config = dataclasses.replace(self.config, mass=self.estimator.mass)
        if self._spare_mpc is None or self._spare_mpc.config != config:
            self._spare_mpc = LandingMpc(config)
        return self._spare_mpc

    def on_state(self, state):
        """One RobotState of LANDING (or of STAND with the MPC kept on) -> LandingStep."""
        now = stamp_seconds(state.header.stamp)
        if self.next_solve_time is not None and now < self.next_solve_time - 1e-6:
            return LandingStep()
        try:
            x, contacts, _ = self.estimator.estimate(state, self.last_euler)
        except ValueError as error:
            return LandingStep(note=f'refused state (tick {state.control_tick}): {error}')
        mask = np.array(state.foot_contact, dtype=bool)
        if mask.shape != (len(CONTACT_NAMES),):
            return LandingStep(note=f'state has {mask.size} contact flags, '
                                    f'expected {len(CONTACT_NAMES)}')
        step = LandingStep()
        if self.reference is None:
            if not mask.any():
                return LandingStep(note='LANDING with no foot in contact: waiting')
            step.started = self._start_landing(state, x, contacts)
        if self.full_contact_landing:
            mask[:] = True
        period = 1.0 / self.config.rate_hz
        if self.next_solve_time is None:
            # The touchdown's solve plans for the velocity before the impact, which the ground
            # stops within ~30 ms; a period of its force lifted the robot off again (the hop).
            impact = self.config.impact_resolve_s
            self.next_solve_time = now + (impact if 0.0 < impact < period else period)
        else:
            # The next boundary after now (a boundary missed for lack of states is skipped,
            # not caught up with a burst of solves).
            self.next_solve_time += period * max(1.0, math.floor(
                (now - self.next_solve_time) / period + 1e-9) + 1.0)
        step.mask = mask
        try:
            # The paper's set-point: the CoM over the centre of all four contact points.
            reference = self.reference.trajectory(contacts, self.config.horizon)
            elapsed = None if self.last_solve_call is None else now - self.last_solve_call
            self.last_solve_call = now
            step.solution = self.mpc.solve(x, contacts, mask, reference, elapsed)
        except NoContactError as error:
            step.note = f'no solve: {error}'
            return step
        except ValueError as error:
            step.note = f'no solve (tick {state.control_tick}): {error}'
            return step
        self.last_euler = x[0:3]
        return step

    def _start_landing(self, state, x, contacts):
        inertia = self.estimator.body_inertia(state)
        self.mpc = self._spare_landing_mpc()
        self._spare_mpc = None
        self.mpc.set_body_inertia((inertia[0, 0], inertia[1, 1], inertia[2, 2],
                                   inertia[0, 1], inertia[0, 2], inertia[1, 2]))
        self.reference = LandingReference(x, self.config.height_offset, self.config.pitch_limit,
                                          self.landing_tilt, self.landing_yaw,
                                          max_height=self.stand_com_height)
        height = self.reference.height_over(contacts[:, 2].mean())
        return (f'landing: touchdown CoM height {x[5]:.3f} m, reference height '
                f'{height:.3f} m, orientation '
                f'{np.round(self.reference.orientation, 3).tolist()}, lumped inertia diag '
                f'{np.round(np.diag(inertia), 4).tolist()} kg m^2')


def landing_euler_of(orientation):
    """(roll, pitch, yaw) ZYX of a geometry_msgs Quaternion (ValueError if not a rotation)."""
    quat = np.array([orientation.x, orientation.y, orientation.z, orientation.w], dtype=float)
    norm = np.linalg.norm(quat)
    if not (np.all(np.isfinite(quat)) and 0.5 < norm < 1.5):
        raise ValueError(f'quaternion {quat} is not a rotation')
    quat /= norm
    rotation = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).matrix()
    euler = rotation_to_euler_zyx(rotation)
    return float(euler[0]), float(euler[1]), float(euler[2])
