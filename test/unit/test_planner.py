"""Tests of humanoid_planner: kinematics, motion selector, AAKD/KD solves, the exact check."""

import math

import numpy as np
import pytest

pytest.importorskip('casadi')
pytest.importorskip('pinocchio')

from scipy.spatial.transform import Rotation  # noqa: E402
from humanoid_description import centroidal  # noqa: E402
from humanoid_planner import layout as lay  # noqa: E402
from humanoid_planner.exact_check import torque_ratios  # noqa: E402
from humanoid_planner.kinematics import (NC, RobotKinematics, leg_joint_order,  # noqa: E402
                                         rotation_matrix, rotation_to_quaternion_xyzw)
from humanoid_planner.motions import MotionLibrary  # noqa: E402

SEVEN = ('backflip', 'frontflip', 'spin180', 'forward_jump', 'lateral_jump',
         'platform_backflip', 'table_jump')
RESIDUAL_TOL = 1e-5
BOUND_TOL = 1e-6


@pytest.fixture(scope='module')
def planner(shared_planner):
    # The run's one planner (test/conftest.py): the node's settings (config/planner.yaml) and
    # the run's plan cache, shared with the closed-loop and graph runs, so each request is
    # solved once per test run.
    return shared_planner


@pytest.fixture(scope='module')
def library():
    return MotionLibrary.from_yaml()


# ---- kinematics ------------------------------------------------------------------------------


def _pin_state(q):
    rot = rotation_matrix('yxz', q[3:6])
    return np.concatenate([q[:3], rotation_to_quaternion_xyzw(rot), q[6:]]), rot


def test_symbolic_kinematics_match_pinocchio():
    import pinocchio as pin
    from humanoid_description.joints import CONTACT_NAMES
    from humanoid_description.model import load_pinocchio_model
    kin = RobotKinematics('yxz')
    model = load_pinocchio_model()
    data = model.createData()
    rng = np.random.default_rng(3)
    q = np.concatenate([[0.1, -0.2, 0.6], [2.5, 0.2, -0.3], rng.uniform(-0.4, 0.4, 16)])
    qd = rng.normal(size=22)
    q_pin, rot = _pin_state(q)
    omega = np.array(kin.angular_velocity()(q[3:6], qd[3:6])).ravel()
    v_pin = np.concatenate([rot.T @ qd[:3], rot.T @ omega, qd[6:]])
    pin.ccrba(model, data, q_pin, v_pin)
    cam = np.array(kin.cam_function()(q, qd)).ravel()
    assert np.allclose(cam, data.hg.angular, atol=1e-9)
    assert np.allclose(np.array(kin.com_function()(q)).ravel(),
                       pin.centerOfMass(model, data, q_pin), atol=1e-9)
    pin.framesForwardKinematics(model, data, q_pin)
    contacts = np.array(kin.contact_function()(q)).reshape(NC, 3)
    for i, name in enumerate(CONTACT_NAMES):
        assert np.allclose(contacts[i], data.oMf[model.getFrameId(name)].translation, atol=1e-9)
    # Frames in the base frame (the flight's knee separation): base pose taken out.
    knees = ('left_lower_leg', 'right_lower_leg')
    in_base = np.array(kin.base_frame_position_function(knees)(q)).T
    oMb = pin.SE3(rot, q[:3])
    for i, name in enumerate(knees):
        expected = oMb.actInv(data.oMf[model.getFrameId(name)].translation)
        assert np.allclose(in_base[i], expected, atol=1e-9)
    # eq. (14) at the reference is exactly -S J^T f.
    force = rng.normal(size=12) * 80
    pin.computeJointJacobians(model, data, q_pin)
    pin.updateFramePlacements(model, data)
    tau = np.zeros(22)
    for i, name in enumerate(CONTACT_NAMES):
        jac = pin.getFrameJacobian(model, data, model.getFrameId(name), pin.LOCAL_WORLD_ALIGNED)
        tau -= jac[:3].T @ force[3 * i:3 * i + 3]
    approx = np.array(kin.approximate_torque_function()(q, q, force)).ravel()
    assert np.allclose(approx, tau[6:][list(leg_joint_order())], atol=1e-9)
    # Away from the reference only the first-order error remains.
    q_ref = q.copy()
    q_ref[6:] += 0.05
    approx_off = np.array(kin.approximate_torque_function()(q, q_ref, force)).ravel()
    assert np.max(np.abs(approx_off - approx)) < 0.05 * np.max(np.abs(approx)) + 0.5


@pytest.mark.parametrize('sequence', ['yxz', 'zyx'])
def test_angular_velocity_matches_rotation_derivative(sequence):
    kin_omega = __import__('humanoid_planner.kinematics', fromlist=['x'])
    omega_fn = kin_omega.angular_velocity_function(sequence)
    alpha = np.array([-4.0, 0.3, -0.2])
    rate = np.array([12.0, -1.0, 0.5])
    eps = 1e-6
    rot = rotation_matrix(sequence, alpha)
    drot = (rotation_matrix(sequence, alpha + eps * rate)
            - rotation_matrix(sequence, alpha - eps * rate)) / (2 * eps)
    skew = drot @ rot.T
    omega = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    assert np.allclose(np.array(omega_fn(alpha, rate)).ravel(), omega, atol=1e-6)


def test_quaternion_of_rotation():
    for angle in np.linspace(-2 * math.pi, 2 * math.pi, 9):
        rot = rotation_matrix('yxz', [angle, 0.1, 0.2])
        x, y, z, w = rotation_to_quaternion_xyzw(rot)
        back = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert np.allclose(back, rot, atol=1e-12)


# ---- motion selector -------------------------------------------------------------------------


def test_library_has_the_seven_motions(library):
    assert set(SEVEN) <= set(library.names())
    flip = library.task('backflip')
    # The flips touch down short of their turn by the turn their landing makes.
    assert flip.sequence == 'yxz'
    assert flip.rotation == pytest.approx(-2 * math.pi + library.spec('backflip').landing_turn)
    assert 0.0 < library.spec('backflip').landing_turn < 0.5
    # Its tuck keeps the heels further apart than the planner's default for every motion.
    assert flip.min_flight_foot_separation == 0.12
    assert library.task('spin180').min_flight_foot_separation is None
    front = library.task('frontflip')
    assert front.rotation == pytest.approx(2 * math.pi - library.spec('frontflip').landing_turn)
    assert 0.0 < library.spec('frontflip').landing_turn < 0.5
    assert library.task('spin180').rotation == pytest.approx(math.pi)
    assert library.task('forward_jump', ['distance'], [0.5]).displacement[0] == 0.5
    assert library.task('lateral_jump').displacement[1] == pytest.approx(0.3)
    platform = library.task('platform_backflip')
    assert platform.start_surface == pytest.approx(0.4) and platform.landing_surface == 0.0
    assert platform.min_touchdown_knee_height > 0.0 and flip.min_touchdown_knee_height > 0.0
    assert library.task('frontflip').min_touchdown_knee_height == 0.0
    # The back flips keep their own AAKD torque margin; the others use the planner's.
    assert flip.torque_margin == pytest.approx(0.85)
    assert library.task('frontflip').torque_margin is None
    assert platform.min_contact_force == pytest.approx(10.0) and flip.min_contact_force is None
    table = library.task('table_jump')
    assert table.landing_surface == pytest.approx(0.25) and table.landing_x_min > 0.25


@pytest.mark.parametrize('names, values, fragment', [
    (['distance'], [0.9], 'outside its range'),
    (['distance'], [0.1], 'outside its range'),
    (['distance'], [float('nan')], 'not a finite number'),
    (['distance', 'distance'], [0.3, 0.4], 'given twice'),
    (['distance'], [0.3, 0.4], 'same length'),
    (['height'], [0.3], 'has no parameter'),
])
def test_library_refuses_bad_parameters(library, names, values, fragment):
    with pytest.raises(ValueError, match=fragment):
        library.task('forward_jump', names, values)


def test_library_refuses_unknown_motion(library):
    with pytest.raises(ValueError, match='unknown motion'):
        library.task('moonwalk')


def test_stance_rotation_range_bounds_the_stance_knots(planner):
    import yaml
    from humanoid_planner.motions import default_motions_path
    raw = yaml.safe_load(open(default_motions_path()))
    raw['motions']['backflip']['stance_rotation_range'] = [-0.5, 0.2]
    library = MotionLibrary(raw)
    task = library.task('backflip')
    assert task.stance_rotation_range == (-0.5, 0.2)
    assert MotionLibrary.from_yaml().task('backflip').stance_rotation_range == (-math.inf,
                                                                                 math.inf)
    x0 = planner.reference(task)[0]
    problem, _ = planner.problem(task, 'aakd', 60.0)     # the shape later tests solve
    lbx, ubx, _, _ = planner.bounds(task, x0, problem)
    lbx, ubx = lbx.reshape(task.n_knots - 1, lay.NX), ubx.reshape(task.n_knots - 1, lay.NX)
    main = lay.SLICES['base_orientation'].start
    assert np.all(lbx[:task.n_stance, main] == -0.5) and np.all(ubx[:task.n_stance, main] == 0.2)
    assert np.all(lbx[task.n_stance:-1, main] < -6.0)     # flight: free
    raw['motions']['backflip']['stance_rotation_range'] = [0.2, -0.5]
    with pytest.raises(ValueError, match='low < high'):
        MotionLibrary(raw)


def test_a_motion_may_plan_at_its_own_friction_coefficient(planner):
    import yaml
    from humanoid_planner.motions import default_motions_path
    raw = yaml.safe_load(open(default_motions_path()))
    assert 'friction_coefficient' not in raw['motions']['spin180']
    spin = MotionLibrary(raw).task('spin180')
    assert spin.friction_coefficient is None
    assert planner.motion_setting(spin, 'friction_coefficient') == \
        planner.settings.friction_coefficient
    flip = planner.library.task('backflip')
    assert flip.friction_coefficient == raw['motions']['backflip']['friction_coefficient']
    assert planner.motion_setting(flip, 'friction_coefficient') == flip.friction_coefficient
    assert flip.friction_coefficient < planner.settings.friction_coefficient
    for bad in (0.0, 2.0, 'high'):
        raw['motions']['spin180']['friction_coefficient'] = bad
        with pytest.raises(ValueError, match='friction_coefficient'):
            MotionLibrary(raw)


def test_the_touchdown_capture_point_target_lies_along_the_turn():
    import yaml
    from humanoid_planner.motions import default_motions_path
    raw = yaml.safe_load(open(default_motions_path()))
    raw['terminal']['capture_point_along_turn'] = -0.1
    for name in ('backflip', 'frontflip', 'platform_backflip'):
        raw['motions'][name].pop('capture_point_along_turn', None)
    library = MotionLibrary(raw)
    # A pitch about +y (front flip) carries the body over its feet towards +x, a back flip
    # towards -x: short of the turn is behind the feet for one, ahead of them for the other.
    assert library.task('frontflip').capture_point_target == pytest.approx((-0.1, 0.0))
    assert library.task('backflip').capture_point_target == pytest.approx((0.1, 0.0))
    assert library.task('platform_backflip').capture_point_target == pytest.approx((0.1, 0.0))
    # No horizontal turn, no place: the jumps and the spin (a turn about the vertical).
    for name in ('spin180', 'forward_jump', 'lateral_jump', 'vertical_jump', 'table_jump'):
        assert library.task(name).capture_point_target == (0.0, 0.0), name
    raw['motions']['frontflip']['capture_point_along_turn'] = -0.05
    assert MotionLibrary(raw).task('frontflip').capture_point_target == pytest.approx((-0.05, 0))
    for where, bad in (('terminal', 0.5), ('frontflip', -0.3), ('frontflip', 'far')):
        broken = yaml.safe_load(open(default_motions_path()))
        table = broken['terminal'] if where == 'terminal' else broken['motions'][where]
        table['capture_point_along_turn'] = bad
        with pytest.raises(ValueError, match='capture_point_along_turn'):
            MotionLibrary(broken)


def test_a_motion_may_set_its_own_knot_spacing_capture_time_landing_turn_and_approach():
    import yaml
    from humanoid_planner.motions import default_motions_path
    raw = yaml.safe_load(open(default_motions_path()))
    spin = raw['motions']['spin180']
    for key in ('dt', 'capture_time_scale', 'landing_turn'):
        spin.pop(key, None)
    plain = MotionLibrary(raw).task('spin180')
    assert plain.dt == raw['dt']
    assert plain.capture_time_scale == raw['terminal']['capture_time_scale']
    assert plain.rotation == pytest.approx(math.pi)
    spin.update(dt=0.02, capture_time_scale=0.5, landing_turn=0.1)
    own = MotionLibrary(raw).task('spin180')
    assert own.dt == 0.02 and own.n_stance == round(spin['stance_duration'] / 0.02)
    assert own.capture_time_scale == 0.5
    assert own.rotation == pytest.approx(math.pi - 0.1)
    # A negative turn (a back flip) touches down short of it too.
    raw['motions']['backflip']['landing_turn'] = 0.1
    assert MotionLibrary(raw).task('backflip').rotation == pytest.approx(-2 * math.pi + 0.1)
    # A landing turn needs a turn to shorten.
    raw['motions']['vertical_jump']['landing_turn'] = 0.1
    with pytest.raises(ValueError, match='landing_turn 0.1 rad must be under its rotation'):
        MotionLibrary(raw).task('vertical_jump')
    assert own.max_touchdown_foot_speed is None and own.max_touchdown_turn_rate is None
    spin.update(max_touchdown_foot_speed=2.0, max_touchdown_turn_rate=10.0,
                min_touchdown_shoulder_pitch=-0.8)
    bounded = MotionLibrary(raw).task('spin180')
    assert (bounded.max_touchdown_foot_speed, bounded.max_touchdown_turn_rate,
            bounded.min_touchdown_shoulder_pitch) == (2.0, 10.0, -0.8)
    # The forearms' box clearance holds only where there is a box.
    assert bounded.arm_edge_clearance is None
    spin.update(arm_edge_clearance=0.05, max_touchdown_shoulder_abad=0.5)
    assert MotionLibrary(raw).task('spin180').arm_edge_clearance is None
    assert MotionLibrary(raw).task('spin180').max_touchdown_shoulder_abad == 0.5
    assert MotionLibrary(raw).task('platform_backflip').arm_edge_clearance > 0.0
    for key, bad in (('dt', 0.0), ('capture_time_scale', 1.5), ('landing_turn', -0.1),
                     ('max_touchdown_foot_speed', 0.0), ('max_touchdown_turn_rate', -1.0),
                     ('min_touchdown_shoulder_pitch', 0.5), ('min_flight_foot_separation', 0.5),
                     ('arm_edge_clearance', -0.01), ('max_touchdown_shoulder_abad', 3.0)):
        broken = yaml.safe_load(open(default_motions_path()))
        broken['motions']['spin180'][key] = bad
        with pytest.raises(ValueError, match=f'spin180.{key}'):
            MotionLibrary(broken)


def test_flips_are_sagittally_symmetric(library):
    import yaml
    from humanoid_planner.motions import default_motions_path
    symmetric = {name for name in SEVEN if library.task(name).sagittal_symmetry}
    assert symmetric == {'backflip', 'frontflip', 'platform_backflip'}
    raw = yaml.safe_load(open(default_motions_path()))
    raw['motions']['spin180']['sagittal_symmetry'] = 'yes'
    with pytest.raises(ValueError, match='sagittal_symmetry must be true or false'):
        MotionLibrary(raw)


def test_reference_starts_standing_and_reaches_terminal_state(planner):
    task = planner.library.task('backflip')
    ref = planner.reference(task)
    assert ref.shape == (task.n_knots, lay.NX)
    contacts = ref[0, lay.C].reshape(NC, 3)
    assert np.allclose(contacts[:, 2], 0.0, atol=1e-9)
    assert np.allclose(ref[0, lay.QD], 0.0)
    assert ref[-1, lay.SLICES['base_orientation']][0] == pytest.approx(task.rotation)
    assert np.isclose(ref[0, lay.F][2::3].sum(), planner.kinematics('yxz').mass * lay.GRAVITY,
                      rtol=1e-6)


# ---- solves ------------------------------------------------------------------------------------


def check_plan(planner, plan, task):
    """Assert the plan holds every constraint of the formulation and its terminal set."""
    stats = plan.stats
    assert stats.success, stats.solver_status
    assert stats.max_dynamics_residual < RESIDUAL_TOL
    for group in ('dynamics', 'kinematics', 'continuity', 'friction', 'joint_acceleration',
                  'capture_point_over_feet'):
        assert stats.residuals[group] < RESIDUAL_TOL, group
    model = planner.pin_model
    assert np.all(plan.joint_position >= model.lowerPositionLimit[7:] - BOUND_TOL)
    assert np.all(plan.joint_position <= model.upperPositionLimit[7:] + BOUND_TOL)
    mu = planner.motion_setting(task, 'friction_coefficient')
    forces = plan.contact_force
    stance = plan.in_contact[:, 0]
    floor = planner.motion_setting(task, 'min_contact_force')
    assert np.all(forces[stance][..., 2] >= floor - BOUND_TOL)
    assert np.all(np.abs(forces[stance][..., :2]) <= mu * forces[stance][..., 2:3] + 1e-5)
    assert np.all(forces[~stance] == 0.0)
    start = plan.contact_position[0]
    assert np.allclose(plan.contact_position[stance], start, atol=1e-9)
    assert np.allclose(start[:, 2], task.start_surface, atol=1e-6)
    assert np.all(plan.contact_position[~stance][..., 2] >= min(0.0, task.landing_surface)
                  - BOUND_TOL)
    # Centroidal dynamics, recomputed from the arrays.
    mass = planner.kinematics(task.sequence).mass
    for k in range(1, plan.n_knots):
        total = forces[k].sum(axis=0) + mass * np.array([0.0, 0.0, -lay.GRAVITY])
        assert np.allclose(mass * plan.com_acceleration[k], total, atol=1e-4)
        moment = np.cross(plan.contact_position[k] - plan.com_position[k], forces[k]).sum(0)
        assert np.allclose(plan.cam_rate[k], moment, atol=1e-4)
        # Backward Euler in stance; in flight the exact ballistic trapezoid.
        step = (plan.com_velocity[k] if k <= task.n_stance
                else 0.5 * (plan.com_velocity[k] + plan.com_velocity[k - 1]))
        assert np.allclose(plan.com_position[k] - plan.com_position[k - 1], task.dt * step,
                           atol=1e-7)
    # Terminal set.
    err = stats.terminal_error
    assert abs(err['rotation']) <= task.rotation_tolerance + 1e-6
    assert err['secondary_angles'] <= task.secondary_angle_tolerance + 1e-6
    assert abs(err['displacement_x']) <= task.displacement_tolerance[0] + 1e-6
    assert abs(err['displacement_y']) <= task.displacement_tolerance[1] + 1e-6
    assert err['contact_height'] < 1e-6
    assert plan.com_position[-1, 2] >= task.landing_surface + task.min_touchdown_com_height - 1e-6
    landing = plan.contact_position[-1]
    assert np.all(landing[:, 0] >= task.landing_x_min - 1e-6)
    assert np.all(landing[:, 0] <= task.landing_x_max + 1e-6)
    assert plan.touchdown_time == pytest.approx(plan.time[-1])
    assert plan.liftoff_time == pytest.approx(plan.time[plan.liftoff_index])
    check_self_collision_and_landing_stance(planner, plan, task)


def check_self_collision_and_landing_stance(planner, plan, task):
    """The constraints not in the paper (planner.bounds, optimizer), from the arrays."""
    import pinocchio as pin
    from humanoid_description.joints import CONTACT_NAMES, joint_index
    settings = planner.settings
    stance = plan.in_contact[:, 0]
    # Base above the torso-down line in stance.
    assert np.all(plan.base_position[stance, 2]
                  >= task.start_surface + settings.min_stance_base_height - BOUND_TOL)
    # Forearms above the start surface in stance, from MuJoCo's geoms of the same model.
    lowest = forearm_lowest_points(plan)[stance]
    assert lowest.min() >= task.start_surface + settings.min_stance_forearm_height - BOUND_TOL
    # Feet apart in flight, in the base frame.
    left = [CONTACT_NAMES.index(n) for n in ('left_toe', 'left_heel')]
    right = [CONTACT_NAMES.index(n) for n in ('right_toe', 'right_heel')]
    for k in np.nonzero(~stance)[0]:
        x, y, z, w = plan.base_orientation[k]
        base_y_axis = pin.Quaternion(w, x, y, z).matrix()[:, 1]
        apart = (plan.contact_position[k, left] - plan.contact_position[k, right]) @ base_y_axis
        least = (settings.min_flight_foot_separation if task.min_flight_foot_separation is None
                 else task.min_flight_foot_separation)
        assert np.all(apart >= least - 1e-5), (k, apart)
    # A landing stance at touchdown.
    for side in ('left', 'right'):
        yaw = plan.joint_position[-1, joint_index(f'{side}_hip_yaw')]
        abad = plan.joint_position[-1, joint_index(f'{side}_hip_abad')]
        assert abs(yaw) <= settings.touchdown_hip_yaw_limit + BOUND_TOL
        assert -settings.max_flight_hip_adduction - BOUND_TOL <= abad
        assert abad <= settings.touchdown_hip_abduction_limit + BOUND_TOL
    # The capture point of the momentum about the feet (the vertical fall's moment included),
    # over the feet: humanoid_description.centroidal's, not the planner's CasADi row.
    height = planner.reference(task)[-1, lay.R][2] - task.landing_surface
    mass = planner.kinematics(task.sequence).mass
    feet_centre = plan.contact_position[-1].mean(axis=0)
    about_feet = centroidal.momentum_about_feet(plan.cam[-1], feet_centre - plan.com_position[-1],
                                                mass * plan.com_velocity[-1])
    speed = np.array([about_feet[1], -about_feet[0]]) / (mass * height)
    capture = (plan.com_position[-1, :2]
               + task.capture_time_scale * math.sqrt(height / lay.GRAVITY) * speed)
    feet = feet_centre[:2] + np.asarray(task.capture_point_target)
    assert np.all(np.abs(feet - capture) <= task.capture_point_over_feet + 1e-5)
    if task.min_touchdown_knee_height > 0.0:
        from humanoid_description.model import load_pinocchio_model
        model = load_pinocchio_model()
        data = model.createData()
        x, y, z, w = plan.base_orientation[-1]
        q = np.concatenate([plan.base_position[-1], [x, y, z, w], plan.joint_position[-1]])
        pin.framesForwardKinematics(model, data, q)
        for frame in ('left_lower_leg', 'right_lower_leg'):
            knee = data.oMf[model.getFrameId(frame)].translation[2]
            assert knee >= task.landing_surface + task.min_touchdown_knee_height - 1e-5, frame
    if task.max_touchdown_foot_speed is not None:
        # Backward differences, as the continuity rows: feet relative to the CoM.
        from humanoid_planner.optimizer import FOOT_APPROACH_KNOTS
        for k in range(plan.n_knots - FOOT_APPROACH_KNOTS, plan.n_knots):
            feet = (plan.contact_position[k] - plan.contact_position[k - 1]) / plan.dt
            relative = feet - plan.com_velocity[k]
            assert np.abs(relative).max() <= task.max_touchdown_foot_speed + 1e-4, (k, relative)
    if task.min_flight_knee_separation is not None:
        from humanoid_description.model import load_pinocchio_model
        model = load_pinocchio_model()
        data = model.createData()
        for k in np.nonzero(~stance)[0]:
            q = np.concatenate([plan.base_position[k], plan.base_orientation[k],
                                plan.joint_position[k]])
            pin.framesForwardKinematics(model, data, q)
            left_knee, right_knee = (data.oMf[model.getFrameId(f)].translation
                                     for f in ('left_lower_leg', 'right_lower_leg'))
            x, y, z, w = plan.base_orientation[k]
            base_y_axis = pin.Quaternion(w, x, y, z).matrix()[:, 1]
            apart = (left_knee - right_knee) @ base_y_axis
            assert apart >= task.min_flight_knee_separation - 1e-5, (k, apart)
    if task.min_touchdown_shoulder_pitch is not None:
        from humanoid_description.joints import joint_index
        for side in ('left', 'right'):
            pitch = plan.joint_position[-1, joint_index(f'{side}_shoulder_pitch')]
            assert pitch >= task.min_touchdown_shoulder_pitch - BOUND_TOL, (side, pitch)
    if task.max_touchdown_shoulder_abad is not None:
        from humanoid_description.joints import joint_index
        for side in ('left', 'right'):
            abad = plan.joint_position[-1, joint_index(f'{side}_shoulder_abad')]
            assert abad <= task.max_touchdown_shoulder_abad + BOUND_TOL, (side, abad)
    if task.arm_edge_clearance is not None:
        check_forearms_clear_the_box(plan, task)
    if task.max_touchdown_turn_rate is not None:
        rate = (plan.base_angles[-1, 0] - plan.base_angles[-2, 0]) / plan.dt
        assert abs(rate) <= task.max_touchdown_turn_rate + 1e-4, rate
    if task.sagittal_symmetry:
        from humanoid_planner.optimizer import MIRRORED_JOINTS
        from humanoid_planner.planner import SYMMETRY_TOLERANCE
        left, right = np.array(MIRRORED_JOINTS).T
        halves = plan.joint_position[:, left] - plan.joint_position[:, right]
        assert np.abs(halves).max() <= SYMMETRY_TOLERANCE + 1e-6
        assert np.abs(plan.base_angles[:, 1:]).max() <= SYMMETRY_TOLERANCE + 1e-6


def forearm_lowest_points(plan):
    """(n_knots,) the lowest point of either forearm's collision cylinder at each knot, by
    MuJoCo's kinematics of the scene's model (the end caps' lowest points)."""
    import mujoco

    from humanoid_description.joints import JOINT_NAMES
    from humanoid_description.model import build_mujoco_spec
    model = build_mujoco_spec('flat').compile()
    data = mujoco.MjData(model)
    address = [model.jnt_qposadr[model.joint(name).id] for name in JOINT_NAMES]
    geoms = [g for g in range(model.ngeom)
             if model.body(model.geom_bodyid[g]).name in ('left_lower_arm', 'right_lower_arm')]
    assert geoms and all(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER for g in geoms)
    lowest = []
    for k in range(plan.n_knots):
        x, y, z, w = plan.base_orientation[k]
        data.qpos[:7] = [*plan.base_position[k], w, x, y, z]
        data.qpos[address] = plan.joint_position[k]
        mujoco.mj_kinematics(model, data)
        points = []
        for g in geoms:
            radius, half = model.geom_size[g][:2]
            axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
            drop = radius * np.sqrt(max(0.0, 1.0 - axis[2] ** 2))
            points += [data.geom_xpos[g][2] + sign * half * axis[2] - drop for sign in (1, -1)]
        lowest.append(min(points))
    return np.array(lowest)


def check_forearms_clear_the_box(plan, task, samples=23):
    """Each forearm cylinder, sampled densely along its axis, stays out of the scene's box
    (x past its edge, under its top) by its radius plus most of the clearance in flight. The
    planner bounds three axis points through a smooth step; this measures the distance."""
    import pinocchio as pin
    from humanoid_description.model import link_collision_cylinder, load_pinocchio_model
    from humanoid_planner.optimizer import FOREARM_LINKS
    model = load_pinocchio_model()
    data = model.createData()
    least = np.inf
    for k in np.nonzero(~plan.in_contact[:, 0])[0]:
        q = np.concatenate([plan.base_position[k], plan.base_orientation[k],
                            plan.joint_position[k]])
        pin.framesForwardKinematics(model, data, q)
        for link in FOREARM_LINKS:
            centre, axis, radius, length = link_collision_cylinder(link)
            oMf = data.oMf[model.getFrameId(link)]
            for fraction in np.linspace(-0.5, 0.5, samples):
                point = oMf.act(centre + fraction * length * axis)
                outside = np.array([max(task.box_edge - point[0], 0.0),
                                    max(point[2] - task.box_height, 0.0)])
                least = min(least, np.linalg.norm(outside) - radius)
    assert least >= 0.5 * task.arm_edge_clearance, least


def test_forearm_cylinders_come_from_the_urdf():
    from humanoid_description.model import link_collision_cylinder
    from humanoid_planner.optimizer import FOREARM_LINKS
    for link in FOREARM_LINKS:
        centre, axis, radius, length = link_collision_cylinder(link)
        assert np.allclose(centre, [0.0, 0.0, -0.14]) and np.allclose(axis, [0.0, 0.0, 1.0])
        assert (radius, length) == (0.025, 0.22)
    with pytest.raises(ValueError, match='no cylinder collision'):
        link_collision_cylinder('left_hand')


def test_forearm_clearance_is_negative_inside_the_box_and_positive_clear_of_it():
    from humanoid_description.model import platform_back_edge, scene_surface_height
    from humanoid_description.poses import pose_joint_positions
    from humanoid_planner.optimizer import forearm_clearance_function
    clearance = forearm_clearance_function(RobotKinematics('yxz'))
    height, edge = scene_surface_height('platform'), platform_back_edge()

    def rows(base, box_height=height):
        x = np.zeros(lay.NX)
        x[lay.Q][0:3] = base
        x[lay.Q][6:] = pose_joint_positions('stand')
        return np.asarray(clearance(x, edge, box_height, 0.05)).ravel()

    assert rows([0.0, 0.0, height + 0.6]).min() > 0.0     # standing on the platform
    assert rows([0.0, 0.0, 0.4]).max() < 0.0              # forearms inside it
    assert rows([edge - 0.5, 0.0, 0.4]).min() > 0.0       # well behind its back edge
    assert rows([0.0, 0.0, 0.4], box_height=0.0).min() > 0.0   # no box: the ground only


def test_vertical_jump_aakd(planner):
    task = planner.library.task('vertical_jump')
    plan = planner.plan('vertical_jump', 'aakd')
    check_plan(planner, plan, task)
    assert plan.stats.max_torque_ratio <= 1.0
    assert plan.com_position[task.n_stance + task.n_flight // 2, 2] > plan.com_position[0, 2]
    again = planner.plan('vertical_jump', 'aakd')
    assert again.stats.from_cache


def test_plan_cache_between_planner_processes(planner, tmp_path, monkeypatch):
    """A plan solved by one Planner is served by another from the disk cache, bit for bit;
    another setting misses."""
    from dataclasses import replace

    from humanoid_planner.plan_cache import PlanCache
    from humanoid_planner.planner import Planner
    plan = planner.plan('vertical_jump', 'aakd')
    first = Planner(planner.settings, plan_cache=PlanCache(str(tmp_path)))
    task, mode = first.validate('vertical_jump', 'aakd')
    assert first.cached(task, mode) is None
    # first "solves" (the module's solve, not repeated here) and stores it.
    monkeypatch.setattr(first, '_solve', lambda *_: replace(plan, stats=replace(
        plan.stats, from_cache=False)))
    assert not first.plan('vertical_jump', 'aakd').stats.from_cache
    second = Planner(planner.settings, plan_cache=PlanCache(str(tmp_path)))
    served = second.plan('vertical_jump', 'aakd')
    assert served.stats.from_cache
    assert np.array_equal(served.joint_position, plan.joint_position)
    assert served.stats.solve_time_s == plan.stats.solve_time_s
    weights = {**planner.settings.weights, 'base_position': 3.0}
    other = Planner(replace(planner.settings, weights=weights),
                    plan_cache=PlanCache(str(tmp_path)))
    assert other.cached(task, mode) is None


def test_plan_to_msg(planner):
    pytest.importorskip('humanoid_msgs')
    from humanoid_planner.conversion import plan_to_msg
    plan = planner.plan('vertical_jump', 'aakd')
    msg = plan_to_msg(plan)
    assert len(msg.knots) == plan.n_knots
    assert msg.knots[-1].time == pytest.approx(plan.touchdown_time)
    assert list(msg.knots[0].in_contact) == [True] * 4
    assert msg.stats.max_torque_ratio == pytest.approx(plan.stats.max_torque_ratio)
    assert len(msg.landing_joint_position) == 16


@pytest.mark.slow
def test_backflip_aakd_within_limits_kd_not(planner):
    task = planner.library.task('backflip')
    aakd = planner.plan('backflip', 'aakd')
    check_plan(planner, aakd, task)
    # Every knot within the model by the exact check, the flight's included: without the
    # flight-torque cuts the hip ab/ad closes the legs into the touchdown knot at 1.21 of its
    # limit (the torso still turning at 4-10 rad/s).
    assert aakd.stats.success
    assert aakd.stats.max_torque_ratio <= 1.0, aakd.stats.max_torque_ratio_per_joint
    assert aakd.base_angles[-1, 0] == pytest.approx(task.rotation, abs=0.051)
    assert task.rotation > -2 * math.pi       # the landing turns on to the full flip
    # ... and its set-point is where that turn ends: the touchdown turned by it about y.
    assert task.landing_turn == pytest.approx(-planner.library.spec('backflip').landing_turn)
    touchdown = Rotation.from_quat(aakd.base_orientation[-1])
    landing = Rotation.from_quat(aakd.landing_base_orientation)
    turn = (landing * touchdown.inv()).as_rotvec()
    assert turn == pytest.approx([0.0, task.landing_turn, 0.0], abs=1e-6)
    kd = planner.plan('backflip', 'kd')
    check_plan(planner, kd, task)
    assert stance_torque_ratio(planner, kd) > 1.0


def stance_torque_ratio(planner, plan):
    """The exact check's largest torque ratio over the stance knots."""
    ratios, _ = torque_ratios(planner.actuators, planner.battery, plan.joint_velocity,
                              plan.exact_joint_torque)
    return ratios[plan.in_contact[:, 0]].max()


@pytest.mark.slow
@pytest.mark.parametrize('motion', [m for m in SEVEN if m != 'backflip'])
def test_all_motions_aakd(planner, motion):
    task = planner.library.task(motion)
    plan = planner.plan(motion, 'aakd')
    check_plan(planner, plan, task)
    assert plan.stats.max_torque_ratio <= 1.0, plan.stats.max_torque_ratio_per_joint


@pytest.mark.slow
@pytest.mark.parametrize('where', ['flight', 'stance'])
def test_a_torque_cut_is_the_exact_torque_to_first_order(planner, where):
    """The cut of a knot reproduces the exact eq. (13) torque at the solution and follows it
    to first order (the error of a small step is second order in the step); a stance knot's
    also in its contact forces."""
    from humanoid_planner.optimizer import FLIGHT_TORQUE_COLUMNS, NJ, STANCE_TORQUE_COLUMNS
    task = planner.library.task('backflip')
    plan = planner.plan('backflip', 'aakd')
    # The touchdown knot, in flight; the stance's deepest push, where the legs accelerate most.
    knot = plan.n_knots - 1 if where == 'flight' else task.n_stance - 2
    n_columns = FLIGHT_TORQUE_COLUMNS if where == 'flight' else STANCE_TORQUE_COLUMNS
    kin = planner.kinematics(task.sequence)
    tau_min, tau_max, cut = planner._torque_cut(task, plan, knot)
    assert np.all(tau_min < 0.0) and np.all(tau_max > 0.0)
    assert cut.size == NJ * (1 + n_columns)
    offset, gain = cut[:NJ], cut[NJ:].reshape(NJ, n_columns, order='F')
    prev, current = plan.knots[knot - 1], plan.knots[knot]

    def columns(p, c):
        parts = [c[lay.Q], c[lay.QD], p[lay.QD]] + ([c[lay.F]] if where == 'stance' else [])
        return np.concatenate(parts)

    exact = planner._pair_torque(kin, task.sequence, task.dt, prev, current)
    assert offset + gain @ columns(prev, current) == pytest.approx(exact, abs=1e-6)
    rng = np.random.default_rng(0)
    direction_prev, direction = np.zeros(lay.NX), np.zeros(lay.NX)
    direction[lay.Q.start + 6:lay.QD.stop] = rng.normal(size=lay.QD.stop - lay.Q.start - 6)
    direction_prev[lay.QD] = rng.normal(size=lay.QD.stop - lay.QD.start)
    if where == 'stance':
        direction[lay.F] = 20.0 * rng.normal(size=lay.F.stop - lay.F.start)   # N
    errors = []
    for step in (1e-2, 5e-3):
        p, c = prev + step * direction_prev, current + step * direction
        linear = offset + gain @ columns(p, c)
        errors.append(np.abs(planner._pair_torque(kin, task.sequence, task.dt, p, c)
                             - linear).max())
    assert errors[1] < 0.35 * errors[0]     # second order: a half step, a quarter error


def test_a_rows_knot_is_found_from_its_place_in_g(planner):
    """worst_row maps a row of g to its constraint group and decision knot (a failed solve's
    report names where it is furthest from feasible)."""
    task = planner.library.task('spin180')
    problem, _ = planner.problem(task, 'aakd')
    size = sum(size for _, _, size in problem.groups)
    assert sum(per_knot * count for _, _, per_knot, _, count in problem.term_rows) == size
    for name, first, per_knot, knot, count in problem.term_rows:
        if not per_knot:
            continue
        violation = np.zeros(size)
        violation[first + (count - 1) * per_knot + per_knot - 1] = 0.5   # its last knot's last row
        assert problem.worst_row(violation) == (name, 0.5, knot + count - 1)
