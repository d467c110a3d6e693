"""A plan moved into the frame the robot stands in: a planar rigid transform of a MotionPlan.

The planner plans every motion in one canonical frame (standing at the origin, facing +x, on
the scene's start surface). The phase manager measures where the robot stands before a
take-off (the centre of its four contact points, the feet's heading: a plan's stance is its
feet, and a body turned over planted feet is the WBIC's to square) and moves the plan there
by a rotation about z and a horizontal translation, so the WBIC and the MPC track a plan that
starts where the robot is. Every world-frame quantity of the plan moves: positions (base, CoM,
contact points, landing CoM) rotate about the plan's start point and translate; vectors
(velocities, accelerations, angular momentum, forces, the target axis) rotate; orientations
compose with the heading change. Joint quantities and times are frame-free. Heights stay: the
start surface is the scene's, not the robot's to choose (start_problem checks the feet are on
it).

ROS-free: the message is read and written by attribute (duck-typed), copied first.
"""
import copy
import math
from dataclasses import dataclass

import numpy as np

from humanoid_description.stance import feet_heading


@dataclass(frozen=True)
class PlanarPose:
    """Where a robot stands: x, y (m) of the centre of its contact points, heading yaw (rad)
    of its feet (stance.feet_heading), and the contact points' mean height z (m)."""

    x: float
    y: float
    yaw: float
    z: float = 0.0


def quat_tilt(x, y, z, w):
    """Angle (rad) between a quaternion's z axis and the world's."""
    up_z = 1.0 - 2.0 * (x * x + y * y)
    return math.acos(max(-1.0, min(1.0, up_z)))


def wrap_angle(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def plan_start_pose(plan):
    """PlanarPose of a MotionPlan message's first knot (its contact points)."""
    return measured_pose([[p.x, p.y, p.z] for p in plan.knots[0].contact_position])


def measured_pose(contact_points):
    """PlanarPose of a standing robot from its contact points (4, 3) (world, by the
    kinematics, in CONTACT_NAMES order)."""
    points = np.asarray(contact_points, dtype=float).reshape(-1, 3)
    centre = points.mean(axis=0)
    return PlanarPose(float(centre[0]), float(centre[1]), feet_heading(points),
                      float(centre[2]))


@dataclass(frozen=True)
class PlanarTransform:
    """p -> R(yaw) (p - origin) + target in x, y (z unchanged); vectors -> R(yaw) v."""

    yaw: float
    origin: tuple       # (x, y) the source pose's point
    target: tuple       # (x, y) where it goes

    @classmethod
    def between(cls, source, destination):
        """The transform that puts PlanarPose source on destination (heading and point)."""
        return cls(wrap_angle(destination.yaw - source.yaw), (source.x, source.y),
                   (destination.x, destination.y))

    @property
    def rotation(self):
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def inverse(self):
        return PlanarTransform(-self.yaw, self.target, self.origin)

    def point(self, p):
        p = np.asarray(p, dtype=float)
        offset = p - np.array([self.origin[0], self.origin[1], 0.0])
        return self.rotation @ offset + np.array([self.target[0], self.target[1], 0.0])

    def vector(self, v):
        return self.rotation @ np.asarray(v, dtype=float)

    def quaternion(self, q_xyzw):
        """The heading change composed on the left: q' = q_z(yaw) q (xyzw)."""
        x, y, z, w = (float(v) for v in q_xyzw)
        hz, hw = math.sin(0.5 * self.yaw), math.cos(0.5 * self.yaw)
        # (0, 0, hz, hw) * (x, y, z, w)
        return np.array([hw * x - hz * y, hw * y + hz * x, hw * z + hz * w, hw * w - hz * z])

    @property
    def distance(self):
        """Horizontal distance (m) the plan's start point moves."""
        return math.hypot(self.target[0] - self.origin[0], self.target[1] - self.origin[1])


def _get(msg):
    return np.array([msg.x, msg.y, msg.z], dtype=float)


def _set(msg, values):
    msg.x, msg.y, msg.z = (float(v) for v in values)


def _set_quat(msg, values):
    msg.x, msg.y, msg.z, msg.w = (float(v) for v in values)


def _quat(msg):
    return (msg.x, msg.y, msg.z, msg.w)


def transform_plan(plan, transform):
    """A copy of a MotionPlan message moved by a PlanarTransform (module docstring)."""
    out = copy.deepcopy(plan)
    point, vector = transform.point, transform.vector
    for knot in out.knots:
        pose, twist = knot.base_pose, knot.base_twist
        _set(pose.position, point(_get(pose.position)))
        _set_quat(pose.orientation, transform.quaternion(_quat(pose.orientation)))
        _set(twist.linear, vector(_get(twist.linear)))
        _set(twist.angular, vector(_get(twist.angular)))
        _set(knot.com_position, point(_get(knot.com_position)))
        _set(knot.com_velocity, vector(_get(knot.com_velocity)))
        _set(knot.com_acceleration, vector(_get(knot.com_acceleration)))
        _set(knot.centroidal_angular_momentum, vector(_get(knot.centroidal_angular_momentum)))
        for contact in knot.contact_position:
            _set(contact, point(_get(contact)))
        for force in knot.contact_force:
            _set(force, vector(_get(force)))
    _set_quat(out.landing_base_orientation,
              transform.quaternion(_quat(out.landing_base_orientation)))
    _set(out.landing_com_position, point(_get(out.landing_com_position)))
    _set(out.target_axis, vector(_get(out.target_axis)))
    return out


@dataclass(frozen=True)
class StartLimits:
    """What a standing start must satisfy (config/phase_manager.yaml says why each)."""

    linear_speed: float          # m/s, base
    angular_speed: float         # rad/s, base
    tilt: float                  # rad, torso from upright
    surface_tolerance: float     # m, feet from the plan's start surface
    fixed_distance: float        # m, a box scene's start point from the plan's
    fixed_yaw: float             # rad, a box scene's heading from the plan's


def stillness_problem(contacts, linear_speed, angular_speed, tilt, limits):
    """'' if the robot stands still now (four contacts closed, the base slower than the limits,
    upright within limits.tilt), else what is not, with the values."""
    problems = []
    open_points = [i for i, closed in enumerate(contacts) if not closed]
    if open_points:
        problems.append(f'{len(open_points)} of {len(contacts)} foot contacts open')
    if not linear_speed < limits.linear_speed:
        problems.append(f'base speed {linear_speed:.2f} m/s (limit {limits.linear_speed:.2f})')
    if not angular_speed < limits.angular_speed:
        problems.append(f'base rate {angular_speed:.2f} rad/s (limit '
                        f'{limits.angular_speed:.2f})')
    if not tilt < limits.tilt:
        problems.append(f'torso tilted {tilt:.3f} rad (limit {limits.tilt:.3f})')
    return '; '.join(problems)


def start_problem(plan_pose, robot_pose, fixed_frame, limits):
    """'' if a plan starting at PlanarPose plan_pose can start from robot_pose, else why not.

    The feet must be on the plan's start surface (a plan made on the platform cannot start on
    the ground). fixed_frame: the plan's scene has a box placed in the world, so the plan is
    the world's and may not move: the robot must stand at the plan's start.
    """
    height = robot_pose.z - plan_pose.z
    if abs(height) > limits.surface_tolerance:
        return (f'the feet are {height:+.3f} m from the plan\'s start surface (z '
                f'{plan_pose.z:.3f} m; limit {limits.surface_tolerance:.3f} m)')
    if fixed_frame:
        distance = math.hypot(robot_pose.x - plan_pose.x, robot_pose.y - plan_pose.y)
        turn = abs(wrap_angle(robot_pose.yaw - plan_pose.yaw))
        if distance > limits.fixed_distance or turn > limits.fixed_yaw:
            return (f'the scene\'s box is fixed in the world and the plan with it: the robot '
                    f'stands {distance:.3f} m (limit {limits.fixed_distance:.3f}) and '
                    f'{turn:.3f} rad (limit {limits.fixed_yaw:.3f}) from the plan\'s start; '
                    f'reset the sim')
    return ''


class ContactKinematics:
    """World positions of the four contact points of a robot state (Pinocchio, the URDF's
    model), built on first use."""

    def __init__(self, model=None):
        self._model = model
        self._data = None
        self._frames = None

    def contact_points(self, base_position, base_quat_xyzw, joint_position):
        import pinocchio as pin

        from humanoid_description.joints import CONTACT_NAMES
        if self._model is None:
            from humanoid_description.model import load_pinocchio_model
            self._model = load_pinocchio_model()
        if self._data is None:
            self._data = self._model.createData()
            self._frames = [self._model.getFrameId(name) for name in CONTACT_NAMES]
        quat = np.asarray(base_quat_xyzw, dtype=float)
        q = np.concatenate([np.asarray(base_position, dtype=float), quat / np.linalg.norm(quat),
                            np.asarray(joint_position, dtype=float)])
        pin.framesForwardKinematics(self._model, self._data, q)
        return np.array([self._data.oMf[frame].translation for frame in self._frames])
