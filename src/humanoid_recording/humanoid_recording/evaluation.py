"""Success of a motion run, measured from its bag alone (never from the controllers' opinion).

Criteria (issue "Acrobatics end to end"), each a figure in the report:
- after the first touchdown (a foot sensor closed with its point on the ground or the support
  surface, by the robot's kinematics: not a heel on the other heel in the air), for
  `window_s` (2 s) of sim time: torso tilt < 0.6 rad, torso height
  above 60 % of its standing height over the support surface, no contact of any body but the
  feet, and at the end a base speed < 0.3 m/s;
- rotation about the motion's axis within 15 deg of the target, landing position within 0.1 m;
- applied torque inside the actuator model at every recorded sample (recomputed here from the
  recorded joint speed and bus voltage with the actuator library), the torque asked for (before
  the clip) outside it on at most 2 % of the physics steps of take-off (the sim's per-step
  counters), bus voltage never under 30 V (and never held at that floor by the battery model:
  the demand would have taken it under);
- torque quality (torque_quality.py, config/evaluation.yaml): no joint's applied torque outside
  the actuator model's interval at the joint speed and bus voltage recorded with it for more
  than `max_ticks_outside_envelope` samples in a row, and, in the landing window, no joint's
  torque chattering more than `max_reversals_per_s`.
"""
import math
from dataclasses import dataclass

import numpy as np

from humanoid_description import graph
from humanoid_description.joints import JOINT_NAMES, NUM_JOINTS
from humanoid_recording.bag_reader import Bag, BagError, read_bag
from humanoid_recording.torque_quality import (TorqueQualitySettings, matching_samples,
                                               torque_quality)

TILT_LIMIT = 0.6
HEIGHT_FRACTION = 0.6
END_SPEED_LIMIT = 0.3
ROTATION_TOLERANCE = math.radians(15.0)
POSITION_TOLERANCE = 0.1
TAKEOFF_SATURATION_LIMIT = 0.02
BUS_FLOOR = 30.0
# Contact must stay open this long to count as lift-off (debounces take-off chatter).
# s all four contacts open to count as the flight: the plans' shortest flight is 0.35 s, while
# a take-off's crouch unloads the feet for up to ~30 ms (seen: a vertical jump's crouch read as
# a 28 ms "flight" put the 2 s landing window on the wrong touchdown).
MIN_FLIGHT_S = 0.1
# m: a foot contact is a touchdown only at a support surface (the ground, or the platform's or
# the table's top): its contact point within this height of one. The touch sensors also close
# when a heel meets the other heel in a flip's tuck, 0.3-0.5 m up: that is not a landing. The
# feet sink < 1 cm into the ground; 5 cm leaves room for a sole edge on a table's rim.
SUPPORT_HEIGHT_TOLERANCE = 0.05
# Torque samples: |applied - interval| must be below this (N m): float round-off only.
TORQUE_TOLERANCE = 1e-6

REQUIRED_TOPICS = (graph.ROBOT_STATE, graph.ACTUATOR_STATE, graph.MOTION_PLAN, graph.CONTROL_PHASE)


@dataclass
class Evaluation:
    """Figures and verdict of one run."""

    figures: dict
    checks: dict
    missing_topics: list

    @property
    def success(self):
        return bool(self.checks) and all(self.checks.values()) and not self.missing_topics

    def failed_checks(self):
        return [name for name, ok in self.checks.items() if not ok]

    def verdict(self):
        """'SUCCESS', or 'FAILED (...)' naming the failed checks and missing topics."""
        if self.success:
            return 'SUCCESS'
        return 'FAILED (' + ', '.join(self.failed_checks() + [
            f'missing {t}' for t in self.missing_topics]) + ')'

    def summary(self):
        """'motion: verdict; rotation, landing error, max tilt' in one line (the rotation only
        for a motion with a rotation target)."""
        fig, nan = self.figures, float('nan')
        rotation = (f'rotation {fig["rotation_achieved_deg"]:.0f} deg, '
                    if 'rotation_achieved_deg' in fig else '')
        return (f'{fig.get("motion") or "?"}: {self.verdict()}; {rotation}landing error '
                f'{fig.get("landing_position_error_m", nan):.3f} m, max tilt '
                f'{fig.get("max_tilt_after_touchdown_rad", nan):.2f} rad')

    def as_dict(self):
        return {'success': self.success,
                'checks': {name: bool(ok) for name, ok in self.checks.items()},
                'failed_checks': self.failed_checks(), 'missing_topics': self.missing_topics,
                **self.figures}


def quaternion_to_matrix(w, x, y, z):
    """Rotation matrices (N, 3, 3) of quaternion arrays."""
    w, x, y, z = (np.asarray(a, dtype=float) for a in (w, x, y, z))
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


ROTATION_AXES = ('roll', 'pitch', 'yaw')


def axis_angle(rotations, axis):
    """Angle (rad, in (-pi, pi]) of rotations (N, 3, 3) about the world 'roll' (x), 'pitch'
    (y) or 'yaw' (z) axis.

    Roll: the angle of the body z axis in the world y-z plane, atan2(-z_y, z_z), positive
    about +x. Pitch: the angle of the body z axis in the world x-z plane, atan2(z_x, z_z),
    positive about +y. Yaw: the angle of the body x axis in the world x-y plane.
    """
    if axis == 'roll':
        return np.arctan2(-rotations[:, 1, 2], rotations[:, 2, 2])
    if axis == 'pitch':
        return np.arctan2(rotations[:, 0, 2], rotations[:, 2, 2])
    if axis == 'yaw':
        return np.arctan2(rotations[:, 1, 0], rotations[:, 0, 0])
    raise ValueError(f'unknown axis {axis!r}')


def accumulated_rotation(rotations, axis):
    """Unwrapped rotation (rad) about a world axis over time (axis_angle, unwrapped sample to
    sample, so a full flip reads 2 pi)."""
    angle = np.unwrap(axis_angle(rotations, axis))
    return angle - angle[0]


def joint_matrix(series, value_field, name_field='name'):
    """(N, NUM_JOINTS) of a per-joint array field, in project joint order.

    Messages that name their joints are reordered by name (empty names: project order);
    joints a message lacks, or an array of the wrong length, give NaN.
    """
    out = np.full((len(series.messages), NUM_JOINTS), np.nan)
    index = {name: i for i, name in enumerate(JOINT_NAMES)}
    for row, message in enumerate(series.messages):
        values = np.asarray(getattr(message, value_field), dtype=float)
        names = list(getattr(message, name_field, []) or [])
        if not names or tuple(names) == JOINT_NAMES:
            if values.shape == (NUM_JOINTS,):
                out[row] = values
            continue
        if len(names) != values.size:
            continue
        for name, value in zip(names, values):
            if name in index:
                out[row, index[name]] = value
    return out


def contact_point_heights(state, model=None):
    """(N, 4) world heights (m) of the contact points of recorded RobotStates, by the robot's
    kinematics from the base pose and the joint angles; NaN where a state has no finite joint
    angles for every joint, and where no sensor is closed (not needed there).

    state: the bag reader's /robot_state series. model: a Pinocchio model of the robot (its
    URDF's, parsed here when None).
    """
    import pinocchio as pin
    from humanoid_description.joints import CONTACT_NAMES
    from humanoid_description.model import load_pinocchio_model
    model = load_pinocchio_model() if model is None else model
    data = model.createData()
    frames = [model.getFrameId(name) for name in CONTACT_NAMES]
    heights = np.full((len(state.messages), len(CONTACT_NAMES)), np.nan)
    all_joints = joint_matrix(state, 'joint_position', 'joint_name')
    for row, message in enumerate(state.messages):
        if not any(message.foot_contact):
            continue
        joints = all_joints[row]
        pose = message.base_pose
        quat = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z,
                         pose.orientation.w])
        if not np.all(np.isfinite(joints)) or not np.linalg.norm(quat) > 0.0:
            continue
        q = np.concatenate([[pose.position.x, pose.position.y, pose.position.z],
                            quat / np.linalg.norm(quat), joints])
        pin.framesForwardKinematics(model, data, q)
        heights[row] = [data.oMf[frame].translation[2] for frame in frames]
    return heights


def contacts_at_support(contacts, heights, surface_heights):
    """Contact flags (N, 4) kept only where the point is within SUPPORT_HEIGHT_TOLERANCE of
    one of surface_heights (m); a point of unknown height (NaN) keeps its flag."""
    heights = np.asarray(heights, dtype=float)
    near = np.isnan(heights)
    for surface in surface_heights:
        near |= np.abs(heights - surface) <= SUPPORT_HEIGHT_TOLERANCE
    return np.asarray(contacts, dtype=bool) & near


def support_heights(plan):
    """Heights (m) of the surfaces a run can stand on: the ground, and the scene's top."""
    if plan is not None and plan.scene in ('platform', 'table'):
        return (0.0, float(plan.scene_height))
    return (0.0,)


def support_contacts(state, plan):
    """Contact flags (N, 4) of a /robot_state series kept only at a support surface of the
    plan's scene (contacts_at_support of contact_point_heights)."""
    contacts = np.asarray(state.field('foot_contact'), dtype=bool)
    return contacts_at_support(contacts, contact_point_heights(state), support_heights(plan))


def first_liftoff_and_touchdown(time, contacts, support_contacts=None):
    """(lift-off, touchdown) sim times from contact flags (N, 4); None where absent.

    The search starts once the robot has first stood on all four contacts (the first ticks
    after a reset may show it settling onto the ground). Lift-off: every sensor open;
    touchdown: the first flag of support_contacts (contacts_at_support; default contacts)
    after it, so a foot that touches the other foot in the air is not the landing.
    """
    airborne = ~contacts.any(axis=1)
    stood = np.flatnonzero(contacts.all(axis=1))
    if stood.size == 0:
        return None, None
    liftoff = None
    for i in np.flatnonzero(airborne[stood[0]:]) + stood[0]:
        j = np.searchsorted(time, time[i] + MIN_FLIGHT_S)
        if j <= len(time) and airborne[i:j].all():
            liftoff = i
            break
    if liftoff is None:
        return None, None
    support = contacts if support_contacts is None else np.asarray(support_contacts, bool)
    after = np.flatnonzero(support[liftoff:].any(axis=1))
    if after.size == 0:
        return float(time[liftoff]), None
    return float(time[liftoff]), float(time[liftoff + after[0]])


def planned_landing_displacement(plan):
    """(2,) horizontal displacement of the plan's landing spot: the mean contact point from
    the first knot to the touchdown knot (the base's, if the knots carry no contacts)."""
    first, last = plan.knots[0], plan.knots[-1]
    if len(first.contact_position) and len(last.contact_position):
        def centre(knot):
            return np.mean([[p.x, p.y] for p in knot.contact_position], axis=0)
        return centre(last) - centre(first)
    return np.array([last.base_pose.position.x - first.base_pose.position.x,
                     last.base_pose.position.y - first.base_pose.position.y])


def _subset(series, mask):
    """The messages of a TopicSeries where mask (over its messages) is true."""
    from humanoid_recording.bag_reader import TopicSeries
    index = np.flatnonzero(mask)
    return TopicSeries(series.topic, series.type, series.log_time_ns[index],
                       series.publish_time_ns[index], [series.raw[i] for i in index],
                       [series.messages[i] for i in index] if series.messages else [])


def take_offs(data):
    """(sim start time, log time ns) of every TAKEOFF on /control_phase, in order."""
    if graph.CONTROL_PHASE not in data:
        return []
    series = data[graph.CONTROL_PHASE]
    return [(float(m.phase_start_time), int(log)) for m, log in
            zip(series.messages, series.log_time_ns) if m.phase_name == 'TAKEOFF']


# The periodic topics a motion of a sequence is cut to (motion_segment).
SEGMENT_TOPICS = (graph.ROBOT_STATE, graph.ACTUATOR_STATE, graph.JOINT_STATES)
# s of log (wall) time read beyond a motion's take-offs: a take-off is logged after the state
# it names (the phase manager's reaction, milliseconds; test_faults bounds it at 0.02 s), and
# the cut itself is on the states' sim time (motion_segment).
SEGMENT_READ_MARGIN_S = 2.0


def motion_log_window(data, motion_index=None):
    """(start_ns, end_ns) of log time that holds the motion_segment of motion_index (None:
    the last) of data's /control_phase, with SEGMENT_READ_MARGIN_S either side; (None, None):
    the whole bag (at most one take-off, or an index motion_segment refuses)."""
    starts = take_offs(data)
    index = len(starts) - 1 if motion_index is None else motion_index
    if len(starts) <= 1 or not 0 <= index < len(starts):
        return None, None
    margin = int(SEGMENT_READ_MARGIN_S * 1e9)
    end = starts[index + 1][1] + margin if index + 1 < len(starts) else None
    return max(starts[index][1] - margin, 0), end


def motion_segment(data, motion_index=None, topics=SEGMENT_TOPICS):
    """The part of a bag that holds one motion of a sequence -> (data, plan, count).

    A bag may hold several motions, one after the other without a reset (each from where the
    previous one left the robot). Motion i is the sim time from its TAKEOFF to the next
    TAKEOFF; its plan, the last /motion_plan recorded before its TAKEOFF (the plan the phase
    manager moved to where the robot stood and executed). motion_index None: the last motion;
    a bag with at most one take-off is judged whole, as one motion. count: the take-offs.
    topics: the periodic topics cut to the motion's time (the others are kept whole)."""
    starts = take_offs(data)
    plans = data.get(graph.MOTION_PLAN)
    plan = plans.messages[-1] if plans is not None and len(plans) else None
    if motion_index is None:
        motion_index = max(len(starts) - 1, 0)
    if motion_index >= max(len(starts), 1) or motion_index < 0:
        raise ValueError(f'motion {motion_index} asked of a bag with {len(starts)} take-offs')
    if not starts:
        return data, plan, 0
    start, log = starts[motion_index]
    if plans is not None:
        before = np.flatnonzero(plans.log_time_ns < log)
        if before.size:
            plan = plans.messages[before[-1]]
    if len(starts) <= 1:
        return data, plan, len(starts)
    end = starts[motion_index + 1][0] if motion_index + 1 < len(starts) else np.inf
    segment = dict(data)
    for topic in topics:
        if topic in data:
            time = data[topic].publish_time_s
            segment[topic] = _subset(data[topic], (time >= start) & (time < end))
    return segment, plan, len(starts)


def plan_heading(plan):
    """Heading (rad) of a plan's start: its first knot's base yaw (0 in the planner's frame;
    the robot's heading once the phase manager moved the plan to where it stood)."""
    if plan is None or not len(plan.knots):
        return 0.0
    o = plan.knots[0].base_pose.orientation
    return math.atan2(2.0 * (o.w * o.z + o.x * o.y), 1.0 - 2.0 * (o.y * o.y + o.z * o.z))


def rotation_target(plan, to_plan):
    """(axis name, target rad) the plan asks for, in the plan's frame: its turn at touchdown
    and the landing's turn after it.

    The plan's target_axis (world, moved with the plan) turned into the plan's frame by
    to_plan; its largest component names the axis, and its sign turns the plan's
    target_rotation (at touchdown) into a right-hand angle about that positive axis. The
    landing then turns on from the touchdown knot's orientation to landing_base_orientation
    (a flip's landing_turn): that angle about the axis is added. A plan that turns by nothing
    is judged on pitch 0. Raises ValueError for a turn about no axis."""
    rotation = float(plan.target_rotation)
    a = plan.target_axis
    axis = to_plan @ np.array([a.x, a.y, a.z], dtype=float)
    if not math.isfinite(rotation) or not np.all(np.isfinite(axis)):
        raise ValueError('the plan\'s target rotation or axis is not finite')
    if rotation == 0.0:
        return 'pitch', 0.0
    if np.linalg.norm(axis) < 0.5:
        raise ValueError(f'the plan turns {rotation:.3f} rad about no axis')
    index = int(np.argmax(np.abs(axis)))
    name = ROTATION_AXES[index]
    target = rotation * float(np.sign(axis[index]))
    if len(plan.knots):
        ends = [plan.knots[-1].base_pose.orientation, plan.landing_base_orientation]
        quat = np.array([[q.w, q.x, q.y, q.z] for q in ends], dtype=float)
        if np.all(np.isfinite(quat)) and np.all(np.linalg.norm(quat, axis=1) > 0.5):
            angles = axis_angle(to_plan @ quaternion_to_matrix(*quat.T), name)
            target += float(np.angle(np.exp(1j * (angles[1] - angles[0]))))
    return name, target


def evaluate_bag(bag_path, actuator_model, window_s=2.0, motion_index=None,
                 torque_settings=None):
    """Evaluate a run's bag; raises BagError if the path is not a bag.

    motion_index: which motion of a bag holding a sequence (motion_segment; None: the last).
    torque_settings: TorqueQualitySettings (None: config/evaluation.yaml's).
    The motion is judged against its recorded plan, in the plan's frame: the rotation about
    the plan's axes (turned by its start heading), the landing spot from where it started."""
    available = Bag(bag_path).topics
    missing = [t for t in REQUIRED_TOPICS if t not in available]
    if graph.ROBOT_STATE in missing or graph.ACTUATOR_STATE in missing:
        return Evaluation({'error': 'the bag lacks /robot_state or /actuator_state'}, {},
                          missing)
    topics = [t for t in REQUIRED_TOPICS if t in available] + (
        [graph.JOINT_STATES] if graph.JOINT_STATES in available else [])
    # The phases and plans first; the 500 Hz streams then only around the motion judged (in a
    # sequence's bag, a third of it for each of three motions: most of the reading is their
    # decoding).
    data = read_bag(bag_path, [t for t in topics if t not in SEGMENT_TOPICS])
    start_ns, end_ns = motion_log_window(data, motion_index)
    data.update(read_bag(bag_path, [t for t in topics if t in SEGMENT_TOPICS],
                         start_ns=start_ns, end_ns=end_ns))
    figures, checks = {}, {}
    data, plan, count = motion_segment(data, motion_index)
    state = data[graph.ROBOT_STATE]
    if not len(state):
        return Evaluation({'error': f'no /robot_state in motion {motion_index}'}, {}, missing)
    motion = plan.motion if plan is not None else ''
    figures['motions_in_bag'] = count
    if count > 1:
        figures['motion_index'] = count - 1 if motion_index is None else motion_index
    figures['motion'] = motion
    time = state.publish_time_s
    position = np.stack([state.field(f'base_pose.position.{a}') for a in 'xyz'], -1)
    quat = [state.field(f'base_pose.orientation.{a}') for a in 'wxyz']
    # In the plan's frame: a back flip from a robot turned round pitches about its own y.
    heading = plan_heading(plan)
    figures['plan_heading_rad'] = heading
    c, sn = math.cos(heading), math.sin(heading)
    to_plan = np.array([[c, sn, 0.0], [-sn, c, 0.0], [0.0, 0.0, 1.0]])
    rotations = to_plan @ quaternion_to_matrix(*quat)
    velocity = np.stack([state.field(f'base_twist.linear.{a}') for a in 'xyz'], -1)
    contacts = np.asarray(state.field('foot_contact'), dtype=bool)
    non_foot = np.asarray(state.field('non_foot_contact'), dtype=bool)
    log_time = state.log_time_s
    figures['sim_duration_s'] = float(time[-1] - time[0])
    wall = float(log_time[-1] - log_time[0])
    figures['real_time_factor'] = figures['sim_duration_s'] / wall if wall > 0 else None

    liftoff, touchdown = first_liftoff_and_touchdown(time, contacts,
                                                     support_contacts(state, plan))
    figures['liftoff_time_s'] = liftoff
    figures['touchdown_time_s'] = touchdown
    if liftoff is not None:
        # Informative: a foot touched something other than a support in the flight (in the
        # back flip's tuck, a heel the other heel).
        flight = (time > liftoff) & (time < (np.inf if touchdown is None else touchdown))
        figures['foot_contact_in_flight'] = bool(contacts[flight].any())
    checks['took_off_and_landed'] = touchdown is not None
    start_height = float(position[0, 2])
    start_surface = plan.scene_height if plan is not None and plan.scene == 'platform' else 0.0
    landing_surface = plan.scene_height if plan is not None and plan.scene == 'table' else 0.0
    standing_height = start_height - start_surface
    figures['standing_height_m'] = standing_height
    if touchdown is not None:
        window = (time >= touchdown) & (time <= touchdown + window_s)
        figures['window_covered_s'] = float(time[window][-1] - touchdown)
        checks['window_recorded'] = figures['window_covered_s'] >= window_s - 0.01
        tilt = np.arccos(np.clip(rotations[window][:, 2, 2], -1.0, 1.0))
        height = position[window, 2] - landing_surface
        figures['max_tilt_after_touchdown_rad'] = float(tilt.max())
        figures['min_height_fraction_after_touchdown'] = float(height.min() / standing_height)
        figures['non_foot_contact_after_touchdown'] = bool(non_foot[window].any())
        figures['end_speed_mps'] = float(np.linalg.norm(velocity[window][-1]))
        checks['tilt'] = figures['max_tilt_after_touchdown_rad'] < TILT_LIMIT
        checks['height'] = figures['min_height_fraction_after_touchdown'] > HEIGHT_FRACTION
        checks['only_feet_touch'] = not figures['non_foot_contact_after_touchdown']
        checks['end_speed'] = figures['end_speed_mps'] < END_SPEED_LIMIT
        end = np.flatnonzero(window)[-1]
        if plan is not None:
            try:
                axis, target = rotation_target(plan, to_plan)
            except ValueError as error:
                figures['rotation_error'] = str(error)
                checks['rotation'] = False
            else:
                rotation = accumulated_rotation(rotations[:end + 1], axis)[-1]
                figures['rotation_axis'] = axis
                figures['rotation_target_deg'] = math.degrees(target)
                figures['rotation_achieved_deg'] = math.degrees(rotation)
                checks['rotation'] = abs(rotation - target) < ROTATION_TOLERANCE
        if plan is not None and plan.knots:
            # Target: the start plus the plan's landing-spot displacement (its feet at
            # touchdown, where the robot comes to rest), compared with where the base rests.
            goal = position[0, :2] + planned_landing_displacement(plan)
            error = float(np.hypot(position[end, 0] - goal[0], position[end, 1] - goal[1]))
            figures['start_position_xy'] = position[0, :2].tolist()
            figures['landing_target_xy'] = goal.tolist()
            figures['landing_position_xy'] = position[end, :2].tolist()
            figures['landing_position_error_m'] = error
            checks['landing_position'] = error < POSITION_TOLERANCE
    _torque_figures(data, actuator_model, liftoff, figures, checks)
    _torque_quality(data, actuator_model, touchdown, window_s, figures, checks,
                    torque_settings or TorqueQualitySettings.from_yaml())
    if plan is not None:
        figures['plan_solve_time_s'] = plan.stats.solve_time_s
        # True: the plan was read from the planner's cache (its solve time is the original's).
        figures['plan_from_cache'] = bool(plan.stats.from_cache)
        figures['plan_max_torque_ratio'] = plan.stats.max_torque_ratio
        figures['plan_mode'] = plan.mode
    return Evaluation(figures, checks, missing)


def _torque_figures(data, actuator_model, liftoff, figures, checks):
    actuator = data[graph.ACTUATOR_STATE]
    time = actuator.publish_time_s
    bus = actuator.field('bus_voltage')
    applied = np.asarray(actuator.field('tau_applied'))
    figures['min_bus_voltage_v'] = float(bus.min())
    figures['bus_floor_active_samples'] = int(np.sum(actuator.field('bus_floor_active')))
    # The battery model holds the bus at the floor when eq. (5) would take it lower (or has no
    # solution): a sample at the floor is a demand that would have taken it under 30 V.
    checks['bus_voltage'] = (figures['min_bus_voltage_v'] >= BUS_FLOOR - 1e-9
                             and figures['bus_floor_active_samples'] == 0)
    # Applied torque against the interval the sim's clip used at that step (recorded with it),
    # and that interval against the actuator library at the recorded bus voltage and the
    # step's joint speed: the clip's interval must be the model's.
    tau_min = np.asarray(actuator.field('tau_min'))
    tau_max = np.asarray(actuator.field('tau_max'))
    excess = np.maximum(applied - tau_max, tau_min - applied)
    figures['max_applied_torque_excess_nm'] = float(max(0.0, excess.max()))
    figures['torque_samples_checked'] = int(excess.shape[0])
    checks['applied_torque_inside_model'] = (figures['max_applied_torque_excess_nm']
                                             <= TORQUE_TOLERANCE)
    if graph.JOINT_STATES in data and len(data[graph.JOINT_STATES]) == len(actuator):
        speed = np.asarray(data[graph.JOINT_STATES].field('velocity'))
        model_min, model_max = actuator_model.torque_limits(speed, bus[:, None])
        # Informative: the published speed is after the step, the clip's is before it.
        figures['interval_vs_model_at_published_speed_nm'] = float(np.max(np.abs(
            np.concatenate([model_min - tau_min, model_max - tau_max]))))
    steps = np.asarray(actuator.field('physics_steps'), dtype=float)
    clipped = np.asarray(actuator.field('steps_any_saturated'), dtype=float)
    takeoff = _phase_mask(data, time, 'TAKEOFF')
    if takeoff is None and liftoff is not None:
        takeoff = time <= liftoff
    if takeoff is not None and steps[takeoff].sum() > 0:
        fraction = float(clipped[takeoff].sum() / steps[takeoff].sum())
        figures['takeoff_clipped_step_fraction'] = fraction
        checks['takeoff_torque_requests'] = fraction <= TAKEOFF_SATURATION_LIMIT
    figures['clipped_step_fraction_all'] = float(clipped.sum() / max(steps.sum(), 1.0))


def _torque_quality(data, actuator_model, touchdown, window_s, figures, checks, settings):
    """The envelope at the recorded speed and the landing's chatter (torque_quality.py)."""
    actuator, state = data[graph.ACTUATOR_STATE], data[graph.ROBOT_STATE]
    order = np.argsort(actuator.publish_time_s, kind='stable')
    time = actuator.publish_time_s[order]
    # The state of the same tick: the joint speed at the end of the step the torque acted in.
    rows, states = matching_samples(time, state.publish_time_s)
    if not rows.size:
        figures['torque_quality_error'] = 'no /robot_state stamped as the /actuator_state'
        checks['applied_torque_in_envelope'] = False
        return
    velocity = joint_matrix(state, 'joint_velocity', 'joint_name')[states]
    applied = np.asarray(actuator.field('tau_applied'), dtype=float)[order][rows]
    bus = np.asarray(actuator.field('bus_voltage'), dtype=float)[order][rows]
    window = None if touchdown is None else (touchdown, touchdown + window_s)
    quality = torque_quality(time[rows], applied, velocity, bus, actuator_model, window,
                             settings, JOINT_NAMES)
    figures.update(quality.figures())
    checks['applied_torque_in_envelope'] = quality.envelope_ok
    if window is not None and quality.chatter_ok is not None:
        checks['landing_chatter'] = quality.chatter_ok


def _phase_mask(data, time, phase_name):
    """Samples of `time` inside the named phase, from /control_phase; None if never entered."""
    if graph.CONTROL_PHASE not in data or not len(data[graph.CONTROL_PHASE]):
        return None
    phases = data[graph.CONTROL_PHASE].messages
    starts = [(p.phase_start_time, p.phase_name) for p in phases]
    mask = np.zeros_like(time, dtype=bool)
    entered = False
    for i, (start, name) in enumerate(starts):
        if name != phase_name:
            continue
        entered = True
        end = starts[i + 1][0] if i + 1 < len(starts) else np.inf
        mask |= (time >= start) & (time < end)
    return mask if entered else None


__all__ = ['BagError', 'Evaluation', 'evaluate_bag', 'accumulated_rotation',
           'contact_point_heights', 'contacts_at_support', 'first_liftoff_and_touchdown',
           'joint_matrix', 'quaternion_to_matrix', 'support_contacts', 'support_heights']


# The phase manager's outcomes (ExecuteMotion result) that end a goal before the motion ran.
NOT_EXECUTED_OUTCOMES = ('PLAN_FAILED', 'ABORTED', 'CANCELED')


def outcome_line(evaluation, execute_result=None, motion=''):
    """The one-line outcome of a run: its real cause first.

    ``evaluation``: the Evaluation of the bag (None when there is no readable bag);
    ``execute_result``: scripts/execute_motion.py's result (motion, accepted, outcome,
    message), if any; ``motion``: the name to use when neither names it. A goal that ended
    before the motion ran (the plan failed or timed out, the robot did not stand still, the
    goal was rejected or no graph answered) is named by that outcome and its message, not by
    the checks of a bag in which nothing moved."""
    result = execute_result if isinstance(execute_result, dict) else {}
    figures = evaluation.figures if evaluation is not None else {}
    name = figures.get('motion') or result.get('motion') or motion or '?'
    outcome = result.get('outcome') or ''
    message = result.get('message') or ''
    if result and not outcome:
        outcome = 'NO_RESULT' if result.get('accepted') else 'NOT_STARTED'
    if outcome in NOT_EXECUTED_OUTCOMES + ('NO_RESULT', 'NOT_STARTED') and not (
            evaluation is not None and evaluation.success):
        return f'{name}: {outcome}' + (f' ({message})' if message else '')
    if evaluation is None:
        return f'{name}: NO_BAG' + (f'; phase manager: {outcome}' if outcome else '')
    line = evaluation.summary() if figures.get('motion') else (
        f'{name}: ' + evaluation.summary().split(': ', 1)[1])
    if not evaluation.success and outcome and outcome != 'STOOD':
        line += f'; phase manager: {outcome}' + (f' ({message})' if message else '')
    return line
