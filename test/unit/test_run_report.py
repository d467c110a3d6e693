"""The run report: every file from a short simulated run, real renders, the torque limit of the
actuator library, Pinocchio's CoM against MuJoCo's, a bag without topics, a non-bag, Table III."""
import json
import sys

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest
from humanoid_msgs.msg import (ActuatorState, ControlPhase, JointCommand, MotionPlan,
                               MpcSolution, PlanKnot, RobotState)
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from humanoid_actuators import load_default_battery, load_default_model
from humanoid_description.centroidal import impact_capture_point
from humanoid_description.joints import CONTACT_NAMES, JOINT_NAMES, LEG_JOINTS, NUM_JOINTS
from humanoid_description.poses import pose_joint_positions
from humanoid_recording.bag_reader import BagError
from humanoid_recording.bag_writer import BagWriter
from humanoid_recording.report.physics import state_arrays
from humanoid_recording.report.planner_table import planner_table, write_planner_table
from humanoid_recording.report.render import RunRenderer, write_video
from script_loader import load_script
from humanoid_recording.report.run_data import load_run
from humanoid_recording.run_report import write_report
from humanoid_sim.simulator import HumanoidSimulator, JointCommandArrays

SIZE = (160, 120)
TICKS = 150  # 0.3 s at 500 Hz
ALL_TOPICS = {
    '/robot_state': 'humanoid_msgs/msg/RobotState',
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/actuator_state': 'humanoid_msgs/msg/ActuatorState',
    '/joint_command': 'humanoid_msgs/msg/JointCommand',
    '/motion_plan': 'humanoid_msgs/msg/MotionPlan',
    '/control_phase': 'humanoid_msgs/msg/ControlPhase',
    '/mpc_solution': 'humanoid_msgs/msg/MpcSolution',
}
PHASES = ((0.0, 'STAND', 'start'), (0.02, 'TAKEOFF', 'execute test'),
          (0.06, 'FLIGHT', 'all four contact sensors open'), (0.16, 'LANDING', 'full contact'))


def stamp(msg, t):
    ns = int(round(t * 1e9))
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 10**9, ns % 10**9


def pd_command():
    leg = np.array([name.split('_', 1)[1] in LEG_JOINTS for name in JOINT_NAMES])
    zeros = np.zeros(NUM_JOINTS)
    return JointCommandArrays(pose_joint_positions('stand'), zeros, zeros,
                              np.where(leg, 400.0, 20.0), np.where(leg, 8.0, 0.5))


def simulated_run(bag_dir, topics=tuple(ALL_TOPICS), bad_stamp_tick=None):
    """Drop the robot from 0.12 m onto the ground under a PD stand command for 0.3 s and record
    it as the graph would. Returns what the sim had at each tick (for the checks)."""
    sim = HumanoidSimulator(load_default_model(), load_default_battery(), 'flat')
    sim.reset('stand')
    sim.reset('stand', base_position=sim.base_position + [0.0, 0.0, 0.12])
    command = pd_command()
    sim.set_command(command)
    writer = BagWriter(bag_dir, compression='none')
    for topic in topics:
        writer.add_topic(topic, ALL_TOPICS[topic])

    def write(topic, t, msg, offset=0):
        if topic in topics:
            writer.write(topic, int((1000.0 + t) * 1e9) + offset, serialize_message(msg))

    plan = MotionPlan(motion='test_drop', mode='aakd', scene='flat', dt=0.05,
                      liftoff_time=0.04, touchdown_time=0.14)
    for k in range(5):
        knot = PlanKnot(time=0.05 * k)
        knot.com_position.z = 0.7 - 0.02 * k
        knot.centroidal_angular_momentum.y = 0.1 * k
        knot.contact_force[0].z = 50.0
        plan.knots.append(knot)
    write('/motion_plan', 0.0, plan)
    for start, name, cause in PHASES:
        phase = ControlPhase(phase_name=name, phase_start_time=start, cause=cause)
        stamp(phase, start)
        write('/control_phase', start, phase, 1)
    base = sim.model.body('base').id
    record = {'time': [], 'qd': [], 'bus': [], 'tau': [], 'com': [], 'angmom': [],
              'com_velocity': [], 'feet': [], 'clip_qd': [], 'clip_bus': []}
    points = [sim.model.site(f'{name}_point').id for name in CONTACT_NAMES]
    for k in range(TICKS):
        sim.step_tick()
        t = sim.time
        mujoco.mj_forward(sim.model, sim.data)  # positions of this state (mj_step leaves the
        mujoco.mj_subtreeVel(sim.model, sim.data)  # kinematics of the one before)
        qd, bus = sim.joint_velocities, sim.bus_voltage
        for key, value in (('time', t), ('qd', qd), ('bus', bus), ('tau', sim.tau_applied),
                           ('com', sim.com_position), ('angmom',
                                                       sim.data.subtree_angmom[base].copy()),
                           ('com_velocity', sim.data.subtree_linvel[base].copy()),
                           ('feet', sim.data.site_xpos[points].mean(axis=0)),
                           ('clip_qd', sim.clip_velocity), ('clip_bus', sim.clip_bus_voltage)):
            record[key].append(np.array(value, dtype=float))
        state = RobotState(control_tick=k, joint_name=list(JOINT_NAMES),
                           joint_position=sim.joint_positions.tolist(),
                           joint_velocity=qd.tolist(),
                           foot_contact=[bool(c) for c in sim.foot_contacts],
                           foot_normal_force=sim.foot_normal_forces.tolist())
        stamp(state, t - 1.0 if k == bad_stamp_tick else t)
        p, quat = sim.base_position, sim.base_quaternion_wxyz
        state.base_pose.position.x, state.base_pose.position.y, state.base_pose.position.z = p
        o = state.base_pose.orientation
        o.w, o.x, o.y, o.z = quat
        lin, ang = sim.base_linear_velocity_world, sim.base_angular_velocity_world
        state.base_twist.linear.x, state.base_twist.linear.y, state.base_twist.linear.z = lin
        state.base_twist.angular.x, state.base_twist.angular.y, state.base_twist.angular.z = ang
        joints = JointState(name=list(JOINT_NAMES), position=sim.joint_positions.tolist(),
                            velocity=qd.tolist(), effort=sim.tau_applied.tolist())
        stamp(joints, t)
        # As the sim node: the interval of the last physics step's clip.
        tau_min, tau_max = sim.actuators.torque_limits(sim.clip_velocity, sim.clip_bus_voltage)
        actuator = ActuatorState(bus_voltage=bus, battery_power=sim.battery_power,
                                 tau_min=tau_min.tolist(), tau_max=tau_max.tolist(),
                                 tau_applied=sim.tau_applied.tolist(), physics_steps=2)
        stamp(actuator, t)
        cmd = JointCommand(control_tick=k, source='test/PD', q_des=command.q_des.tolist(),
                           qd_des=command.qd_des.tolist(), tau_ff=command.tau_ff.tolist(),
                           kp=command.kp.tolist(), kd=command.kd.tolist())
        stamp(cmd, t)
        write('/robot_state', t, state, 2)
        write('/joint_states', t, joints, 3)
        write('/actuator_state', t, actuator, 4)
        write('/joint_command', t, cmd, 5)
        if k % 25 == 0 and t > 0.16:
            mpc = MpcSolution(dt=0.02, horizon=15, contact_mask=[True] * 4, success=True,
                              status='solved',
                              contact_force=np.tile([0.0, 0.0, 50.0], 15 * 4).tolist())
            stamp(mpc, t)
            write('/mpc_solution', t, mpc, 6)
    writer.close()
    return {key: np.asarray(value) for key, value in record.items()}


@pytest.fixture(scope='module')
def full_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp('run')
    record = simulated_run(run_dir / 'bag')
    (run_dir / 'report.json').write_text(json.dumps(
        {'success': False, 'checks': {'tilt': True, 'height': False},
         'failed_checks': ['height'], 'max_tilt_after_touchdown_rad': 0.123456,
         'chatter_window_s': 2.0, 'torque_quality_per_joint': {'left_elbow': {
             'ticks_outside_envelope': 7, 'longest_outside_ticks': 3,
             'max_envelope_excess_nm': 24.75, 'reversals_per_s': 6.5,
             'max_step_share': 2.0}}}))
    report = write_report(run_dir / 'bag', run_dir / 'report', report_json=run_dir /
                          'report.json', frame_size=SIZE, video_size=SIZE)
    return run_dir, record, report


def test_every_file_is_produced(full_run):
    run_dir, _, report = full_run
    expected = {'torque.png', 'tracking_joints.png', 'tracking_centroidal.png', 'timeline.png',
                'keyframes.png', 'landing.png', 'run.mp4', 'index.html'}
    assert set(report.files) == expected
    assert not report.missing_topics and not report.skipped
    for name in expected:
        assert (run_dir / 'report' / name).stat().st_size > 1000, name
    page = (run_dir / 'report' / 'index.html').read_text()
    for name in expected - {'index.html'}:
        assert f'src="{name}"' in page
    assert '0.1235' in page and 'FAILED' in page and 'Incomplete bag' not in page
    # The evaluation's per-joint torque quality: a table of its own, not a figure row.
    quality = page[page.index('<h2>Torque quality</h2>'):]
    assert '<td>left_elbow</td>' in quality and '24.75' in quality and '200' in quality
    assert 'torque_quality_per_joint' not in page
    video = imageio.get_reader(str(run_dir / 'report' / 'run.mp4'))
    frames = [frame for frame in video]
    assert len(frames) == pytest.approx(0.3 * 30, abs=1)  # real time at 30 fps
    assert frames[0].shape == (SIZE[1], SIZE[0], 3)


def test_images_are_real_renders(full_run):
    run_dir, _, report = full_run
    frames = report.keyframes
    assert len(frames) == 8
    for frame in frames:
        assert frame.shape == (SIZE[1], SIZE[0], 3) and frame.std() > 20  # not blank
    for a, b in zip(frames, frames[1:]):
        assert np.abs(a.astype(int) - b.astype(int)).mean() > 0.05  # the robot moves
    strip = imageio.imread(run_dir / 'report' / 'keyframes.png')
    assert strip.shape[1] > 6 * SIZE[0] and strip[..., :3].std() > 20
    # The robot is in the frame: with and without its geoms the centre differs, the edges not.
    run = load_run(run_dir / 'bag')
    states = state_arrays(run)
    i = len(states.time) // 2
    lookat = [states.position[i, 0], states.position[i, 1], 0.45]
    with RunRenderer(width=SIZE[0], height=SIZE[1]) as renderer:
        args = (states.position[i], states.quat_wxyz[i], states.q[i], lookat)
        robot = renderer.render(*args).astype(int)
        empty = renderer.render(*args, show_robot=False).astype(int)
    changed = np.abs(robot - empty).max(axis=2) > 30
    h, w = changed.shape
    assert changed[h // 4:3 * h // 4, w // 3:2 * w // 3].mean() > 0.15
    assert changed[:, w // 4:3 * w // 4].sum() > 0.9 * changed.sum()


def test_torque_limit_matches_the_actuator_library(full_run):
    """The plotted interval is the clip's: the library's at the speed and bus the physics step
    started with (not at the published speed after it)."""
    _, record, report = full_run
    curves = report.torque
    model = load_default_model()
    np.testing.assert_allclose(curves.time, record['time'], atol=1e-9)
    for k in (0, 7, 40, 77, TICKS - 1):
        tau_min, tau_max = model.torque_limits(record['clip_qd'][k], record['clip_bus'][k])
        np.testing.assert_allclose(curves.tau_min[k], tau_min, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(curves.tau_max[k], tau_max, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(curves.applied[k], record['tau'][k])
    assert np.all(curves.excess() < 1e-6)  # the sim clipped to the same model


def test_centroidal_quantities_agree_with_mujoco(full_run):
    _, record, report = full_run
    tracking = report.centroidal
    np.testing.assert_allclose(tracking.com, record['com'], atol=2e-3)
    np.testing.assert_allclose(tracking.angular_momentum, record['angmom'], atol=0.05)
    np.testing.assert_allclose(tracking.plan_time, 0.02 + 0.05 * np.arange(5))  # TAKEOFF start
    assert report.joints.q_des.shape == (TICKS, NUM_JOINTS)
    assert report.forces.mpc_force.shape[1:] == (4, 3)


def test_touchdown_momentum_about_the_feet_agrees_with_mujoco(full_run):
    run_dir, record, report = full_run
    touchdown = report.touchdown
    before = int(np.argmin(np.abs(record['time'] - touchdown.time)))
    planted = int(np.flatnonzero(record['time'] >= report.run.touchdown + 0.02)[0])
    mass = float(np.sum(HumanoidSimulator(load_default_model(), load_default_battery(),
                                          'flat').model.body_mass))
    # MuJoCo's subtree momentum of the root (about the CoM) moved to the settled feet's centre.
    offset = record['com'][before] - record['feet'][planted]
    expected = record['angmom'][before] + np.cross(offset, mass * record['com_velocity'][before])
    assert abs(record['com_velocity'][before][2]) > 1.0      # it is the impact's state
    np.testing.assert_allclose(touchdown.measured, expected, atol=0.01)   # cross term: 0.085
    np.testing.assert_allclose(touchdown.feet_offset, -offset, atol=5e-3)
    # The test plan's knot nearest its touchdown time (0.14 s: 0.15 s): L_G (0, 0.3, 0) at
    # rest, so L_c is L_G.
    np.testing.assert_allclose(touchdown.planned, [0.0, 0.3, 0.0], atol=1e-9)
    # The capture point of that momentum, from MuJoCo's figures: L_c as CoM speed at the
    # CoM's height over the feet, carried for the pendulum's time sqrt(h / g).
    height = offset[2]
    speed = np.array([expected[1], -expected[0]]) / (mass * height)
    np.testing.assert_allclose(touchdown.capture_point,
                               offset[:2] + speed * np.sqrt(height / 9.81), atol=2e-3)
    page = (run_dir / 'report' / 'index.html').read_text()
    assert 'Touchdown: angular momentum about the feet' in page
    assert 'capture point from the feet' in page
    assert 'kg m^2/s, plan +0.00 +0.30 +0.00; capture point (x y) ' in touchdown.summary()


def test_liftoff_momentum_agrees_with_mujoco(full_run):
    run_dir, record, report = full_run
    liftoff = report.liftoff
    run = report.run
    # The drop has no lift-off in its contacts: the FLIGHT phase's start (0.06 s) stands in.
    assert run.liftoff == pytest.approx(0.06)
    state = int(np.flatnonzero(record['time'] >= run.liftoff + 0.002 - 1e-9)[0])
    assert liftoff.time == pytest.approx(record['time'][state])
    np.testing.assert_allclose(liftoff.com_velocity, record['com_velocity'][state], atol=2e-3)
    np.testing.assert_allclose(liftoff.angular_momentum, record['angmom'][state], atol=0.01)
    assert liftoff.com_velocity[2] < -0.5               # it is falling, not at rest
    # The test plan's knot nearest its lift-off time (0.04 s: 0.05 s) has L_G (0, 0.1, 0).
    np.testing.assert_allclose(liftoff.planned_angular_momentum, [0.0, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(liftoff.planned_com_velocity, 0.0)
    assert liftoff.flight_duration == pytest.approx(run.touchdown - run.liftoff)
    assert liftoff.planned_flight_duration == pytest.approx(0.10)
    assert 'Lift-off: the momentum the take-off left with' in (
        run_dir / 'report' / 'index.html').read_text()
    assert liftoff.summary().startswith('lift-off CoM velocity (x y z) ')


def test_flight_table_prints_one_row_per_run(full_run, capsys, tmp_path):
    run_dir, _, report = full_run
    table = load_script('flight_table')
    assert table.main([str(run_dir)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and lines[0].startswith('run ')
    row = lines[1].split()
    assert row[:2] == [run_dir.name, 'failed']            # report.json says so
    assert row[2:4] == [f'{report.liftoff.flight_duration:.3f}', '0.100']
    assert float(row[4]) == pytest.approx(report.liftoff.com_velocity[2], abs=1e-3)
    # A campaign folder: its runs; a folder without one: exit 2.
    campaign = tmp_path / 'campaign'
    campaign.mkdir()
    (campaign / 'test_drop_seed1').symlink_to(run_dir)
    (campaign / 'notes').mkdir()
    assert table.run_folders([str(campaign)]) == [str(campaign / 'test_drop_seed1')]
    assert table.main([str(campaign / 'notes')]) == 2


def test_impact_capture_point_signs():
    # CoM 0.1 m ahead of the feet at 0.6 m, moving back at 0.5 m/s and left at 0.3 m/s, no
    # turn: L_c = (r - c) x m v about the feet; it stops 0.0237 m behind them, 0.0742 m left.
    mass, height = 20.0, 0.6
    offset = np.array([0.1, 0.0, height])
    momentum = np.cross(offset, mass * np.array([-0.5, 0.3, 0.0]))
    xi = impact_capture_point(momentum, -offset, mass)
    lip_time = np.sqrt(height / 9.81)
    np.testing.assert_allclose(xi, [0.1 - 0.5 * lip_time, 0.3 * lip_time], atol=1e-12)
    assert xi[0] == pytest.approx(-0.0237, abs=1e-4)
    with pytest.raises(ValueError):
        impact_capture_point(momentum, offset, mass)   # CoM under the feet


def test_video_falls_back_to_gif_without_ffmpeg(full_run, tmp_path, monkeypatch):
    run_dir, _, _ = full_run
    monkeypatch.setitem(sys.modules, 'imageio_ffmpeg', None)  # import fails
    run = load_run(run_dir / 'bag')
    written = write_video(run, state_arrays(run), tmp_path / 'run.mp4', *SIZE)
    assert written == tmp_path / 'run.gif'
    frames = imageio.mimread(written)
    assert len(frames) == pytest.approx(0.3 * 10, abs=1) and frames[0].std() > 20


def test_bag_without_topics_gives_what_it_can(tmp_path, capsys):
    simulated_run(tmp_path / 'bag', topics=('/robot_state', '/joint_states'), bad_stamp_tick=60)
    status = load_script('report').main([str(tmp_path), '--no-video', '--frame-size', '96x64'])
    assert status == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '/actuator_state' in err[0] and '/mpc_solution' in err[0]
    out = tmp_path / 'report'
    assert {p.name for p in out.iterdir()} == {'timeline.png', 'keyframes.png', 'landing.png',
                                               'index.html'}
    page = (out / 'index.html').read_text()
    assert 'Incomplete bag' in page
    for topic in ('/actuator_state', '/joint_command', '/motion_plan', '/control_phase',
                  '/mpc_solution'):
        assert topic in page
    assert 'torque.png' in page and 'needs /actuator_state' in page
    assert 'stamped earlier' in page  # the mis-stamped state is named and left out
    assert np.all(np.diff(state_arrays(load_run(tmp_path / 'bag')).time) > 0)


def test_a_motion_of_a_sequence_is_reported_with_its_own_plan_and_times(tmp_path):
    from test_evaluation import synthetic_sequence
    synthetic_sequence(tmp_path / 'bag')
    whole = load_run(tmp_path / 'bag')
    assert whole.liftoff == pytest.approx(1.0) and whole.plan.motion == 'backflip'
    spin = load_run(tmp_path / 'bag', motion_index=0)
    flip = load_run(tmp_path / 'bag', motion_index=1)
    # Each motion: its take-off to the next one, the plan it executed, its own phases.
    assert spin.plan.motion == 'spin180' and flip.plan.motion == 'backflip'
    assert spin.takeoff_start == pytest.approx(0.5) and flip.takeoff_start == pytest.approx(4.5)
    assert spin.liftoff == pytest.approx(1.0) and spin.touchdown == pytest.approx(1.5)
    assert flip.liftoff == pytest.approx(5.0) and flip.touchdown == pytest.approx(5.5)
    assert spin.end_time < 4.5 <= flip.start_time
    assert [p.name for p in flip.phases] == ['TAKEOFF', 'FLIGHT', 'LANDING']
    times = state_arrays(flip).time
    assert times[0] >= 4.5 and times[-1] == pytest.approx(8.0, abs=0.01)
    with pytest.raises(ValueError):
        load_run(tmp_path / 'bag', motion_index=2)


def test_report_script_takes_a_motion_of_a_sequence(tmp_path, capsys):
    from test_evaluation import synthetic_sequence
    synthetic_sequence(tmp_path / 'bag')
    (tmp_path / 'report_1_backflip.json').write_text(json.dumps({'motion': 'backflip'}))
    report_script = load_script('report')
    assert report_script.main([str(tmp_path), '--motion-index', '1', '--no-video']) == 0
    assert 'backflip' in (tmp_path / 'report' / 'index.html').read_text()
    assert report_script.main([str(tmp_path), '--motion-index', '2', '--no-video']) == 2
    assert 'motion 2 asked of a bag with 2 take-offs' in capsys.readouterr().err


def test_not_a_bag_is_one_clear_error(tmp_path, capsys):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'x.txt').write_text('hello')
    report = load_script('report')
    assert report.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'not a rosbag2 bag' in err[0]
    (tmp_path / 'notes.mcap').write_text('not mcap')
    assert report.main([str(tmp_path), '--bag', str(tmp_path / 'notes.mcap')]) == 2
    assert 'not an MCAP file' in capsys.readouterr().err
    with pytest.raises(BagError):
        write_report(tmp_path / 'missing', tmp_path / 'out')


def test_planner_table(tmp_path):
    records = [{'motion': 'backflip', 'mode': 'kd', 'success': True, 'solve_time_s': 6.0,
                'iterations': 50, 'max_torque_ratio': 1.9},
               {'motion': 'backflip', 'mode': 'aakd', 'success': True, 'solve_time_s': 9.0,
                'iterations': 55, 'max_torque_ratio': 0.95},
               {'motion': 'backflip', 'mode': 'aakd', 'start': 'warm', 'success': True,
                'solve_time_s': 0.5, 'iterations': 4, 'max_torque_ratio': 0.96},
               {'motion': 'table_jump', 'mode': 'aakd', 'success': False, 'solve_time_s': 3.0,
                'iterations': 80, 'max_torque_ratio': 1.2}]
    rows = planner_table(records)
    assert [r.motion for r in rows] == ['backflip', 'table_jump']
    assert rows[0].overhead_percent == pytest.approx(50.0) and rows[0].paper == (6.51, 8.77)
    path = tmp_path / 'bench.json'
    path.write_text(json.dumps(records))
    files = write_planner_table(path, tmp_path / 'out')
    table = files['table.md'].read_text()
    assert ('| backflip | 6.00 | 9.00 | +50 | 50 | 55 | 1.90 | 0.95 | 0.50 (4) | 6.51 | 8.77 '
            '| +35 |') in table
    assert '3.00 (failed)' in table
    assert '<td>8.77</td>' in files['table.html'].read_text()
    path.write_text('{"not": "records"}')
    with pytest.raises(ValueError):
        write_planner_table(path, tmp_path / 'out')
