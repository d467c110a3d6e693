"""The bag-only evaluation: a synthetic good back flip passes, bad landings fail each check."""
import json
import math

import numpy as np
import pytest
from humanoid_msgs.msg import ActuatorState, ControlPhase, MotionPlan, PlanKnot, RobotState
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from humanoid_actuators import load_default_model
from humanoid_description.joints import JOINT_NAMES, NUM_JOINTS
from humanoid_description.poses import pose_joint_positions
from humanoid_recording.bag_reader import BagError
from humanoid_recording.bag_writer import BagWriter
from humanoid_recording.evaluation import (SUPPORT_HEIGHT_TOLERANCE,
                                           Evaluation, accumulated_rotation,
                                           contacts_at_support, evaluate_bag,
                                           first_liftoff_and_touchdown, quaternion_to_matrix,
                                           rotation_target)
from humanoid_recording.torque_quality import TorqueQualitySettings

DT = 0.002
STAND_Z = 0.61


def stamp(msg, t):
    nanoseconds = int(round(t * 1e9))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(nanoseconds, 1_000_000_000)


def synthetic_backflip(path, fall=False, rotation=-2 * math.pi, torque_excess=0.0,
                       heel_touch=False, bus_floor=False, overspeed_ticks=0, chatter=False):
    """A back flip as the bag would show it: stand 0.5 s, fly 0.5 s rotating, land, stand 2.5 s.

    fall=True tips the torso over after landing. heel_touch=True records the stand pose's
    joint angles (the other bags have none) and closes both heel sensors for 20 ms in the
    tuck, upside down 0.2 s after lift-off, as when the heels strike each other.
    overspeed_ticks: that many samples 0.1 s after touchdown with the left elbow at 40 rad/s
    (past its no-load speed) still given its 10 N m. chatter: the right shoulder ab/ad switches
    between 0 and its peak every tick for 0.1 s after touchdown. The numbers
    are made up; the point is that each criterion reads what the bag says.
    """
    stand_joints = pose_joint_positions('stand').tolist()
    tau_min, tau_max = load_default_model().torque_limits(np.zeros(NUM_JOINTS), 55.0)
    writer = BagWriter(path, compression='none')
    for topic, kind in (('/robot_state', 'humanoid_msgs/msg/RobotState'),
                        ('/actuator_state', 'humanoid_msgs/msg/ActuatorState'),
                        ('/joint_states', 'sensor_msgs/msg/JointState'),
                        ('/motion_plan', 'humanoid_msgs/msg/MotionPlan'),
                        ('/control_phase', 'humanoid_msgs/msg/ControlPhase')):
        writer.add_topic(topic, kind)
    plan = MotionPlan(motion='backflip', mode='aakd', scene='flat',
                      target_rotation=-2 * math.pi)
    plan.target_axis.y = 1.0
    start, knot = PlanKnot(), PlanKnot()      # standing start, feet land 0.15 m behind
    start.base_pose.position.z = STAND_Z
    knot.base_pose.position.x = -0.15
    knot.base_pose.position.z = STAND_Z
    for i, foot_x in enumerate((0.09, -0.05, 0.09, -0.05)):
        start.contact_position[i].x = foot_x
        knot.contact_position[i].x = foot_x - 0.15
    plan.knots = [start, knot]
    plan.stats.solve_time_s = 0.9
    writer.write('/motion_plan', 1, serialize_message(plan))
    phases = [(0.0, 'STAND'), (0.01, 'TAKEOFF'), (0.5, 'FLIGHT'), (1.0, 'LANDING')]
    for start, name in phases:
        phase = ControlPhase(phase_name=name, phase_start_time=start)
        writer.write('/control_phase', int(start * 1e9) + 2, serialize_message(phase))
    for k in range(int(3.5 / DT)):
        t = k * DT
        in_flight = 0.5 <= t < 1.0
        s = min(max((t - 0.5) / 0.5, 0.0), 1.0)
        pitch = rotation * s
        if fall and t > 1.3:
            pitch += min((t - 1.3) * 3.0, 1.5)
        x = -0.15 * s
        z = STAND_Z + (0.3 * math.sin(math.pi * s) if in_flight else 0.0)
        state = RobotState()
        stamp(state, t)
        state.control_tick = k
        state.base_pose.position.x = x
        state.base_pose.position.z = z if not fall or t < 1.3 else max(0.15, z - (t - 1.3))
        state.base_pose.orientation.w = math.cos(pitch / 2)
        state.base_pose.orientation.y = math.sin(pitch / 2)
        state.foot_contact = [not in_flight] * 4
        if heel_touch:
            state.joint_name = list(JOINT_NAMES)
            state.joint_position = stand_joints
            if 0.7 <= t < 0.72:
                state.foot_contact = [False, True, False, True]
        state.non_foot_contact = bool(fall and t > 1.8)
        actuator = ActuatorState()
        stamp(actuator, t)
        actuator.bus_voltage = 55.0
        if bus_floor and 1.0 <= t < 1.0 + DT:     # the impact asks for more than the pack has
            actuator.bus_voltage, actuator.bus_floor_active = 30.0, True
        actuator.tau_applied = [10.0 + torque_excess] * NUM_JOINTS
        if chatter and 1.0 <= t < 1.1:
            actuator.tau_applied[JOINT_NAMES.index('right_shoulder_abad')] = 33.6 * (k % 2)
        state.joint_name = list(JOINT_NAMES)
        state.joint_velocity = [0.0] * NUM_JOINTS
        if 1.1 <= t < 1.1 + (overspeed_ticks - 0.5) * DT:
            state.joint_velocity[JOINT_NAMES.index('left_elbow')] = 40.0
        actuator.tau_min, actuator.tau_max = tau_min.tolist(), tau_max.tolist()
        actuator.physics_steps = 2
        actuator.steps_any_saturated = 0
        joints = JointState(name=list(JOINT_NAMES))
        stamp(joints, t)
        joints.velocity = [0.0] * NUM_JOINTS
        wall = int((1000.0 + t / 2.0) * 1e9)  # 1 s of wall time per 2 s of sim time: RTF 2
        writer.write('/robot_state', wall, serialize_message(state))
        writer.write('/actuator_state', wall, serialize_message(actuator))
        writer.write('/joint_states', wall, serialize_message(joints))
    writer.close()


@pytest.fixture(scope='module')
def actuators():
    return load_default_model()


def test_good_backflip_passes(tmp_path, actuators):
    synthetic_backflip(tmp_path / 'bag')
    evaluation = evaluate_bag(tmp_path / 'bag', actuators)
    assert evaluation.success, evaluation.as_dict()
    fig = evaluation.figures
    assert fig['rotation_achieved_deg'] == pytest.approx(-360.0, abs=1.0)
    assert fig['touchdown_time_s'] == pytest.approx(1.0, abs=DT)
    assert fig['real_time_factor'] == pytest.approx(2.0, rel=0.01)
    assert fig['landing_position_error_m'] < 0.01


def test_feet_touching_each_other_in_the_air_are_not_the_touchdown(tmp_path, actuators):
    # The touch sensors close when a heel strikes the other heel in the tuck: by the robot's
    # kinematics those points are far above any surface, so the landing is the later contact.
    synthetic_backflip(tmp_path / 'bag', heel_touch=True)
    evaluation = evaluate_bag(tmp_path / 'bag', actuators)
    assert evaluation.success, evaluation.as_dict()
    assert evaluation.figures['touchdown_time_s'] == pytest.approx(1.0, abs=DT)
    assert evaluation.figures['foot_contact_in_flight'] is True
    synthetic_backflip(tmp_path / 'plain', heel_touch=False)
    assert evaluate_bag(tmp_path / 'plain', actuators).figures['foot_contact_in_flight'] is False


def test_contacts_count_only_at_a_support_surface():
    contacts = np.ones((4, 4), dtype=bool)
    heights = np.array([[0.004, 0.0, -0.003, 0.01],           # on the ground
                        [0.41, 0.40, 0.3, 0.4 + SUPPORT_HEIGHT_TOLERANCE + 0.01],  # platform
                        [np.nan] * 4,                            # no joint angles: the flag
                        [0.5, 0.5, 0.5, 0.5]])                  # in the air
    support = contacts_at_support(contacts, heights, (0.0, 0.4))
    assert support.tolist() == [[True] * 4, [True, True, False, False], [True] * 4,
                                [False] * 4]
    contacts[0] = False
    assert not contacts_at_support(contacts, heights, (0.0,))[0].any()


def test_fall_after_landing_fails(tmp_path, actuators):
    synthetic_backflip(tmp_path / 'bag', fall=True)
    evaluation = evaluate_bag(tmp_path / 'bag', actuators)
    assert not evaluation.success
    assert {'tilt', 'height', 'only_feet_touch'} <= set(evaluation.failed_checks())


def test_under_rotation_fails(tmp_path, actuators):
    synthetic_backflip(tmp_path / 'bag', rotation=-1.6 * math.pi)
    evaluation = evaluate_bag(tmp_path / 'bag', actuators)
    json.dumps(evaluation.as_dict())  # report.json must be writable whatever failed
    assert {'rotation', 'tilt'} == set(evaluation.failed_checks())  # lands 72 deg short


def test_torque_outside_the_model_fails(tmp_path, actuators):
    synthetic_backflip(tmp_path / 'bag', torque_excess=500.0)
    evaluation = evaluate_bag(tmp_path / 'bag', actuators)
    assert 'applied_torque_inside_model' in evaluation.failed_checks()


def test_torque_outside_the_envelope_at_the_recorded_speed_fails_after_two_ticks(
        tmp_path, actuators):
    # Inside the interval the sim recorded, but the elbow's speed is past its no-load speed:
    # two samples in a row are the 1 ms step's zero-order hold, three a joint run past it
    # (config/evaluation.yaml).
    for ticks, ok in ((2, True), (3, False)):
        synthetic_backflip(tmp_path / f'bag{ticks}', overspeed_ticks=ticks)
        evaluation = evaluate_bag(tmp_path / f'bag{ticks}', actuators)
        assert evaluation.checks['applied_torque_in_envelope'] is ok, ticks
        assert evaluation.checks['applied_torque_inside_model']
        assert evaluation.figures['longest_outside_envelope_ticks'] == ticks
        assert evaluation.figures['longest_outside_envelope_joint'] == 'left_elbow'
        assert evaluation.success is ok


def test_a_chattering_landing_fails_against_a_bound(tmp_path, actuators):
    synthetic_backflip(tmp_path / 'bag', chatter=True)
    bound = TorqueQualitySettings(2, 0.1, 20.0)
    evaluation = evaluate_bag(tmp_path / 'bag', actuators, torque_settings=bound)
    assert evaluation.failed_checks() == ['landing_chatter']
    assert evaluation.figures['max_chatter_joint'] == 'right_shoulder_abad'
    # From 10 N m, 50 samples of 0 / 33.6 N m, back to 10: 50 reversals in the 2 s window.
    assert evaluation.figures['max_chatter_reversals_per_s'] == pytest.approx(25.0, abs=1.0)
    json.dumps(evaluation.as_dict())
    synthetic_backflip(tmp_path / 'quiet')
    assert evaluate_bag(tmp_path / 'quiet', actuators, torque_settings=bound).success


def test_bus_held_at_its_floor_fails(tmp_path, actuators):
    # The battery model clamps the bus at 30 V (eq. (5) has no solution or one below it): the
    # demand would have taken it under, so "never under 30 V" fails, however short.
    synthetic_backflip(tmp_path / 'bag', bus_floor=True)
    evaluation = evaluate_bag(tmp_path / 'bag', actuators)
    assert evaluation.failed_checks() == ['bus_voltage']
    assert evaluation.figures['bus_floor_active_samples'] == 1
    assert evaluation.figures['min_bus_voltage_v'] == pytest.approx(30.0)


def test_not_a_bag_is_one_clear_error(tmp_path, actuators):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'x.txt').write_text('hello')
    with pytest.raises(BagError):
        evaluate_bag(tmp_path / 'bag', actuators)


def test_rotation_and_contact_helpers():
    angles = np.linspace(0, -2 * math.pi, 200)
    rotations = quaternion_to_matrix(np.cos(angles / 2), 0 * angles, np.sin(angles / 2),
                                     0 * angles)
    assert accumulated_rotation(rotations, 'pitch')[-1] == pytest.approx(-2 * math.pi)
    yaw = quaternion_to_matrix(np.cos(angles / 4), 0 * angles, 0 * angles, np.sin(-angles / 4))
    assert accumulated_rotation(yaw, 'yaw')[-1] == pytest.approx(math.pi)
    roll = quaternion_to_matrix(np.cos(angles / 2), np.sin(angles / 2), 0 * angles,
                                0 * angles)
    assert accumulated_rotation(roll, 'roll')[-1] == pytest.approx(-2 * math.pi)
    time = np.arange(100) * 0.01
    contacts = np.ones((100, 4), dtype=bool)
    contacts[40:75] = False  # 0.35 s: the flight
    contacts[20] = False     # 10 ms blip: not a lift-off
    contacts[25:28] = False  # 30 ms: the crouch unloading the feet, not a lift-off either
    assert first_liftoff_and_touchdown(time, contacts) == pytest.approx((0.40, 0.75))
    in_the_air = contacts.copy()
    contacts[55:57] = True   # a heel on the other heel mid-flight: a contact, not a support
    assert first_liftoff_and_touchdown(time, contacts, in_the_air) == pytest.approx((0.40, 0.75))
    assert first_liftoff_and_touchdown(time, contacts)[1] == pytest.approx(0.55)


def test_the_rotation_target_is_the_plans_own():
    # A spin asked for 1.5 rad is judged against 1.5 rad, not the default request's pi; a
    # back flip moved to a robot facing -x turns about its own y (world -y).
    spin = MotionPlan(motion='spin180', target_rotation=1.5)
    spin.target_axis.z = 1.0
    assert rotation_target(spin, np.eye(3)) == ('yaw', 1.5)
    flip = MotionPlan(motion='backflip', target_rotation=-2 * math.pi)
    flip.target_axis.y = -1.0
    turned = np.diag([-1.0, -1.0, 1.0])       # world into the frame of a robot facing -x
    assert rotation_target(flip, turned) == ('pitch', pytest.approx(-2 * math.pi))
    assert rotation_target(flip, np.eye(3)) == ('pitch', pytest.approx(2 * math.pi))
    # A flip's plan touches down 0.2 rad short of its turn (at -2 pi + 0.2, the knot pitched
    # +0.2) and lands on through it (landing_base_orientation upright): -2 pi in all.
    landing = MotionPlan(motion='backflip', target_rotation=-2 * math.pi + 0.2)
    landing.target_axis.y = 1.0
    touchdown = PlanKnot()
    touchdown.base_pose.orientation.w = math.cos(0.1)
    touchdown.base_pose.orientation.y = math.sin(0.1)
    landing.knots = [PlanKnot(), touchdown]
    assert rotation_target(landing, np.eye(3)) == ('pitch', pytest.approx(-2 * math.pi))
    roll = MotionPlan(target_rotation=0.5)
    roll.target_axis.x = 1.0
    assert rotation_target(roll, np.eye(3)) == ('roll', 0.5)
    assert rotation_target(MotionPlan(motion='vertical_jump'), np.eye(3)) == ('pitch', 0.0)
    with pytest.raises(ValueError, match='about no axis'):
        rotation_target(MotionPlan(target_rotation=1.0), np.eye(3))
    nan_axis = MotionPlan(target_rotation=1.0)
    nan_axis.target_axis.z = math.nan
    with pytest.raises(ValueError, match='not finite'):
        rotation_target(nan_axis, np.eye(3))


def test_the_summary_names_only_known_figures():
    line = Evaluation({'motion': 'dance', 'landing_position_error_m': 0.01,
                       'max_tilt_after_touchdown_rad': 0.1}, {'tilt': True}, []).summary()
    assert line == 'dance: SUCCESS; landing error 0.010 m, max tilt 0.10 rad'


def synthetic_sequence(path):
    """A spin (yaw 0 -> pi) then a back flip from where it left the robot, facing -x: one bag,
    two take-offs, each with the plan the phase manager moved to where the robot stood."""
    tau_min, tau_max = load_default_model().torque_limits(np.zeros(NUM_JOINTS), 55.0)
    writer = BagWriter(path, compression='none')
    for topic, kind in (('/robot_state', 'humanoid_msgs/msg/RobotState'),
                        ('/actuator_state', 'humanoid_msgs/msg/ActuatorState'),
                        ('/motion_plan', 'humanoid_msgs/msg/MotionPlan'),
                        ('/control_phase', 'humanoid_msgs/msg/ControlPhase')):
        writer.add_topic(topic, kind)

    def plan(motion, heading, back):
        message = MotionPlan(motion=motion, mode='aakd', scene='flat')
        # The planner's axis (spin: +z pi, back flip: +y -2 pi), moved by the start heading.
        if motion == 'spin180':
            message.target_rotation, message.target_axis.z = math.pi, 1.0
        else:
            message.target_rotation = -2 * math.pi
            message.target_axis.x = -math.sin(heading)
            message.target_axis.y = math.cos(heading)
        start, end = PlanKnot(), PlanKnot()
        for knot, shift in ((start, 0.0), (end, back)):
            knot.base_pose.orientation.z = math.sin(heading / 2)
            knot.base_pose.orientation.w = math.cos(heading / 2)
            for i in range(4):
                knot.contact_position[i].x = shift
        message.knots = [start, end]
        return message
    # (take-off time, motion, start heading, world x displacement of the landing)
    motions = [(0.5, 'spin180', 0.0, 0.0), (4.5, 'backflip', math.pi, 0.15)]
    for start, motion, heading, back in motions:
        log = int((1000.0 + start / 2.0) * 1e9) - 1
        writer.write('/motion_plan', log - 1, serialize_message(plan(motion, heading, back)))
        for offset, name in ((0.0, 'TAKEOFF'), (0.5, 'FLIGHT'), (1.0, 'LANDING')):
            phase = ControlPhase(phase_name=name, phase_start_time=start + offset)
            writer.write('/control_phase', log, serialize_message(phase))
    for k in range(int(8.0 / DT)):
        t = k * DT
        spin = min(max((t - 1.0) / 0.5, 0.0), 1.0)
        flip = min(max((t - 5.0) / 0.5, 0.0), 1.0)
        in_flight = 1.0 <= t < 1.5 or 5.0 <= t < 5.5
        state = RobotState()
        stamp(state, t)
        state.control_tick = k
        state.base_pose.position.x = 0.15 * flip
        state.base_pose.position.z = STAND_Z
        # Yaw pi * spin, then a back flip about the robot's own y (world -y once turned).
        yaw = pin_quat(0.0, 0.0, math.pi * spin)
        pitch = pin_quat(0.0, -2 * math.pi * flip, 0.0)
        q = quat_product(yaw, pitch)
        state.base_pose.orientation.w, state.base_pose.orientation.x = q[0], q[1]
        state.base_pose.orientation.y, state.base_pose.orientation.z = q[2], q[3]
        state.foot_contact = [not in_flight] * 4
        actuator = ActuatorState()
        stamp(actuator, t)
        actuator.bus_voltage = 55.0
        actuator.tau_applied = [10.0] * NUM_JOINTS
        actuator.tau_min, actuator.tau_max = tau_min.tolist(), tau_max.tolist()
        actuator.physics_steps = 2
        wall = int((1000.0 + t / 2.0) * 1e9)
        writer.write('/robot_state', wall, serialize_message(state))
        writer.write('/actuator_state', wall, serialize_message(actuator))
    writer.close()


def pin_quat(roll, pitch, yaw):
    """(w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll), one of the angles non-zero."""
    angle = roll or pitch or yaw
    axis = [float(bool(roll)), float(bool(pitch)), float(bool(yaw))]
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * np.array(axis))])


def quat_product(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def test_each_motion_of_a_sequence_is_judged_in_its_own_plans_frame(tmp_path, actuators):
    synthetic_sequence(tmp_path / 'bag')
    spin = evaluate_bag(tmp_path / 'bag', actuators, motion_index=0)
    assert spin.figures['motion'] == 'spin180' and spin.figures['motions_in_bag'] == 2
    assert spin.figures['rotation_achieved_deg'] == pytest.approx(180.0, abs=1.0)
    assert spin.success, spin.as_dict()
    flip = evaluate_bag(tmp_path / 'bag', actuators, motion_index=1)
    assert flip.figures['motion'] == 'backflip'
    assert flip.figures['plan_heading_rad'] == pytest.approx(math.pi)
    # Facing -x, the back flip pitches about the robot's y: -360 deg in the plan's frame
    # (+360 about the world's), and lands 0.15 m behind the robot (+x in the world).
    assert flip.figures['rotation_achieved_deg'] == pytest.approx(-360.0, abs=1.0)
    assert flip.figures['landing_position_error_m'] < 0.01
    assert flip.success, flip.as_dict()
    assert evaluate_bag(tmp_path / 'bag', actuators).figures['motion'] == 'backflip'
    with pytest.raises(ValueError):
        evaluate_bag(tmp_path / 'bag', actuators, motion_index=2)


def test_the_log_window_of_a_sequences_motion_holds_it_with_a_margin():
    from types import SimpleNamespace

    from humanoid_description import graph
    from humanoid_recording.evaluation import SEGMENT_READ_MARGIN_S, motion_log_window
    margin = int(SEGMENT_READ_MARGIN_S * 1e9)
    phases = [('STAND', 0.0), ('TAKEOFF', 1.0), ('FLIGHT', 1.5), ('STAND', 3.0),
              ('TAKEOFF', 5.0), ('STAND', 7.0), ('TAKEOFF', 9.0)]
    logs = [int(10e9 + 2e9 * i) for i in range(len(phases))]
    series = SimpleNamespace(messages=[SimpleNamespace(phase_name=n, phase_start_time=t)
                                       for n, t in phases], log_time_ns=logs)
    data = {graph.CONTROL_PHASE: series}
    assert motion_log_window(data, 0) == (logs[1] - margin, logs[4] + margin)
    assert motion_log_window(data, 1) == (logs[4] - margin, logs[6] + margin)
    assert motion_log_window(data, 2) == (logs[6] - margin, None)
    assert motion_log_window(data, None) == (logs[6] - margin, None)
    assert motion_log_window(data, 3) == (None, None)          # motion_segment refuses it
    one = {graph.CONTROL_PHASE: SimpleNamespace(messages=series.messages[:3],
                                                log_time_ns=logs[:3])}
    assert motion_log_window(one, None) == (None, None)        # one motion: the whole bag
    assert motion_log_window({}, None) == (None, None)
