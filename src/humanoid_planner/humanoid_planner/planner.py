"""The AAKD / KD planner facade: request -> validated task -> reference -> NLP -> checked plan.

ROS-free. ``Planner(settings).plan(motion, mode, names, values)`` returns a MotionPlan (its
``stats.success`` says whether IPOPT converged); ``Planner.validate`` answers a request it cannot
serve with ValueError without touching the solver. Problems (compiled NLPs) and plans are cached.
"""

import math
import threading
import time
from dataclasses import dataclass, field, fields, replace

import numpy as np
from humanoid_description.joints import (CONTACT_NAMES, JOINT_NAMES, NUM_JOINTS, SIDES,
                                         joint_index)
from humanoid_description.parameters import yaml_parameters
from humanoid_description.stance import feet_heading

from humanoid_planner import layout as lay
from humanoid_planner.exact_check import exact_generalized_forces, torque_ratios
from humanoid_planner.kernels import KernelCache
from humanoid_planner.kinematics import (NC, RobotKinematics, leg_joint_order,
                                         quaternion_to_rotation, rotation_matrix,
                                         rotation_to_angles, rotation_to_quaternion_xyzw)
from humanoid_planner.knot_terms import KnotFunctionCache
from humanoid_planner.motions import MotionLibrary, main_axis_vector
from humanoid_planner.optimizer import (FLIGHT_TORQUE_COLUMNS, FLIGHT_TORQUE_CUT_SIZE,
                                        SECONDARY_ANGLE_BOUND, STANCE_TORQUE_COLUMNS,
                                        STANCE_TORQUE_CUT_SIZE, KinoDynamicProblem)
from humanoid_planner.plan import MotionPlan, PlanStats
from humanoid_planner.plan_cache import state_digest
from humanoid_planner.reference import (build_reference, initial_configuration,
                                        start_configuration)

MODES = ('aakd', 'kd')
SUCCESS_STATUSES = ('Solve_Succeeded', 'Solved_To_Acceptable_Level')
# IPOPT's statuses of a solve stopped by its time limit (User_Requested_Stop: DeadlineCallback).
OUT_OF_TIME_STATUSES = ('User_Requested_Stop', 'Maximum_CpuTime_Exceeded',
                        'Maximum_WallTime_Exceeded')
# The exact check's ratio at which a joint sits on its actuator limit (exact_check.py): an AAKD
# plan above it is not a plan the robot can follow, whatever IPOPT said.
ACTUATOR_LIMIT_RATIO = 1.0
# Torque cuts (Planner._cut_torques): re-solves at most, the share of the model's
# interval a cut allows (the linearisation's error in the next round stays inside the rest:
# 2-3 % of the torque for the joints' changes of a round), and the forward-difference step
# (rad, rad/s, N: 1e-6 of the unit, round-off 1e-10 relative).
TORQUE_CUT_ROUNDS = 4
TORQUE_CUT_FRACTION = 0.97
TORQUE_CUT_STEP = 1e-6
# rad (joints, roll, yaw) and m (base y): how far a sagittally symmetric motion may leave the
# mid-plane; the robot's own asymmetry needs ~1e-3 (see bounds()).
SYMMETRY_TOLERANCE = 0.01
# rad: a measured start's joints may lie this far outside their URDF range (the sim's joint
# limits are soft: a stance under load reads up to a few mrad past them); they are clipped to it.
START_JOINT_LIMIT_SLACK = 0.02
START_DIGITS = 6   # a measured start's q rounded to 1e-6 (m, rad): the plan cache's key

# config/planner.yaml is the one source of the tunables' values (the node declares them from
# it; PlannerSettings() is that file's planner).
FILE_VALUES = yaml_parameters('planner.yaml', 'planner_node')
# eq. (8) weights Q_X, one per block of X_k, in the order of the formulation (layout.py).
DEFAULT_WEIGHTS = {name[len('weights.'):]: float(value) for name, value in FILE_VALUES.items()
                   if name.startswith('weights.')}


def _file(name):
    return FILE_VALUES[name]


# Converged solutions kept per NLP shape for warm starts: both ends and the middle of a
# two-parameter range grid (9), and a few more.
NEIGHBOURS_KEPT = 16
# Share of a request's time limit a warm start may take before the cold solve gets the rest.
WARM_START_TIME_SHARE = 0.5


@dataclass
class Solution:
    """A converged request's primal and dual values (NLP scaling), for warm starts."""

    motion: str
    values: dict          # parameters as fractions of their ranges
    parameters: dict      # as requested
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    groups: tuple = ()    # ((name, first row, rows), ...): lam_g's constraint groups


@dataclass
class PlannerSettings:
    """Tunables of the planner (the node declares each as a ROS parameter; planner.yaml)."""

    # mu of the pyramid |f_x|, |f_y| <= mu f_z (below the WBIC's and the MPC's: see the file)
    friction_coefficient: float = float(_file('friction_coefficient'))
    nominal_bus_voltage: float = float(_file('nominal_bus_voltage'))        # V, full battery
    bus_droop_margin: float = float(_file('bus_droop_margin'))  # V below nominal for AAKD
    torque_margin: float = float(_file('torque_margin'))  # AAKD's share of the linear limits
    max_contact_force: float = float(_file('max_contact_force'))  # N, f_z per point contact
    min_contact_force: float = float(_file('min_contact_force'))  # N, f_z floor in stance
    max_joint_acceleration: float = float(_file('max_joint_acceleration'))  # rad/s^2, |qdd_j|
    max_flight_hip_adduction: float = float(_file('max_flight_hip_adduction'))  # rad
    min_flight_foot_separation: float = float(_file('min_flight_foot_separation'))  # m
    min_stance_base_height: float = float(_file('min_stance_base_height'))  # m, in stance
    min_stance_forearm_height: float = float(_file('min_stance_forearm_height'))  # m, stance
    touchdown_hip_yaw_limit: float = float(_file('touchdown_hip_yaw_limit'))  # rad
    touchdown_hip_abduction_limit: float = float(_file('touchdown_hip_abduction_limit'))  # rad
    terminal_posture_weight: float = float(_file('terminal_posture_weight'))
    acceleration_smoothing: float = float(_file('acceleration_smoothing'))
    time_limit_s: float = float(_file('time_limit_s'))  # default and most CPU time of a solve
    max_iterations: int = int(_file('max_iterations'))
    tolerance: float = float(_file('tolerance'))      # IPOPT tol and constr_viol_tol
    residual_tolerance: float = float(_file('residual_tolerance'))  # a plan's dynamics gap
    cache_size: int = int(_file('cache_size'))
    weights: dict = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))

    RANGES = {
        'friction_coefficient': (0.1, 1.5), 'nominal_bus_voltage': (30.0, 60.0),
        'bus_droop_margin': (0.0, 30.0), 'torque_margin': (0.3, 1.0),
        'max_contact_force': (50.0, 5000.0), 'min_contact_force': (0.0, 100.0),
        'max_joint_acceleration': (1.0, 1e4), 'max_flight_hip_adduction': (0.0, 0.6),
        'min_flight_foot_separation': (0.0, 0.3), 'touchdown_hip_yaw_limit': (0.0, 1.0),
        'touchdown_hip_abduction_limit': (0.0, 0.6), 'min_stance_base_height': (0.0, 0.6),
        'min_stance_forearm_height': (0.0, 0.3),
        'terminal_posture_weight': (0.0, 1e4),
        'acceleration_smoothing': (0.0, 1.0), 'time_limit_s': (0.1, 600.0),
        'max_iterations': (1, 100000), 'tolerance': (1e-10, 1e-3),
        'residual_tolerance': (1e-10, 1e-2), 'cache_size': (0, 1000),
    }

    def __post_init__(self):
        self.check()

    def check(self):
        """ValueError naming the first tunable out of its range."""
        for name, (low, high) in self.RANGES.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)
                    and low <= value <= high):
                raise ValueError(f'{name} = {value!r} outside [{low}, {high}]')
        unknown = set(self.weights) - set(DEFAULT_WEIGHTS)
        if unknown:
            raise ValueError(f'unknown cost weights {sorted(unknown)}')
        for name, value in self.weights.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'weight {name} = {value!r} must be finite and >= 0')
        if self.bus_droop_margin >= self.nominal_bus_voltage:
            raise ValueError('bus_droop_margin must be below nominal_bus_voltage')

    @property
    def planned_bus_voltage(self):
        return self.nominal_bus_voltage - self.bus_droop_margin

    def solver_key(self):
        """The settings a compiled IPOPT instance depends on (its options)."""
        return (self.max_iterations, self.tolerance)

    @classmethod
    def scalar_names(cls):
        return tuple(f.name for f in fields(cls) if f.name != 'weights')


def orientation_arrays(kin, sequence, knots):
    """(angles, rotation matrices, quaternions xyzw, world angular velocities) of NLP knots."""
    angles = knots[:, lay.SLICES['base_orientation']]
    rotations = np.array([rotation_matrix(sequence, a) for a in angles])
    quaternions = np.array([rotation_to_quaternion_xyzw(r) for r in rotations])
    omega_fn = kin.angular_velocity()
    omegas = np.array([np.array(omega_fn(angles[k], knots[k, lay.SLICES['base_angular_rate']]))
                       .ravel() for k in range(len(knots))])
    return angles, rotations, quaternions, omegas


def actuator_limit_failure(mode, ratios, times):
    """Why a plan is refused by the exact check, or '' when it is not.

    ratios: (n, 16) exact torques against the full actuator model (Planner's exact check);
    times: (n,) s. An AAKD plan must stay within ACTUATOR_LIMIT_RATIO at every knot, touchdown
    included; a KD plan is the baseline eq. (14) improves on: its ratio is reported, not held
    against it.
    """
    ratios = np.asarray(ratios, dtype=float)
    if mode != 'aakd' or ratios.size == 0:
        return ''
    if not np.all(np.isfinite(ratios)):
        return 'exact check: a non-finite torque ratio'
    knot, joint = np.unravel_index(int(np.argmax(ratios)), ratios.shape)
    if ratios[knot, joint] <= ACTUATOR_LIMIT_RATIO:
        return ''
    return (f'exact check: {JOINT_NAMES[joint]} at {ratios[knot, joint]:.2f}x its actuator '
            f'limit at knot {knot} of {len(ratios) - 1} (t = {times[knot]:.3f} s)')


def group_multipliers(groups, solution):
    """A solution's constraint multipliers laid out for a problem's g: groups is the problem's
    ((name, first row, rows), ...) in g's order. A group the solution has with the same rows
    keeps its multipliers; one it lacks (a measured start's forearm floor) starts at zero."""
    if tuple(groups) == tuple(solution.groups):
        return solution.lam_g
    source = {name: (first, size) for name, first, size in solution.groups}
    lam_g = np.zeros(sum(size for _, _, size in groups))
    for name, first, size in groups:
        if name in source and source[name][1] == size:
            start = source[name][0]
            lam_g[first:first + size] = solution.lam_g[start:start + size]
    return lam_g


class Planner:
    """Motion selector + kino-dynamic optimisation + exact check, with caches.

    Thread safety: ``plan`` takes a lock (one solve at a time: the machine is small);
    ``validate`` never waits for it.
    """

    def __init__(self, settings=None, motions_path=None, actuator_model=None, battery=None,
                 plan_cache=None, warm_start=True, kernel_cache=None):
        """plan_cache: a plan_cache.PlanCache to keep successful plans on disk (None: only the
        in-memory cache of this process), and with them the converged solutions that warm
        start a neighbouring request. warm_start: start IPOPT from the nearest converged
        request of the same NLP shape (another distance, height or rotation) with its
        multipliers; a warm solve that fails is solved again cold. kernel_cache: a
        kernels.KernelCache of compiled derivative blocks (None: $HUMANOID_KERNEL_CACHE's,
        none if that is empty; False: none, casadi's virtual machine)."""
        import humanoid_actuators
        from humanoid_description.model import load_pinocchio_model
        self.settings = settings or PlannerSettings()
        self.library = MotionLibrary.from_yaml(motions_path)
        self.actuators = actuator_model or humanoid_actuators.load_default_model()
        self.battery = battery or humanoid_actuators.load_default_battery()
        self.pin_model = load_pinocchio_model(armature=self.actuators.reflected_inertia)
        self._pin_data = self.pin_model.createData()
        self._hip_abad_joints = [joint_index(f'{side}_hip_abad') for side in SIDES]
        self._hip_yaw_joints = [joint_index(f'{side}_hip_yaw') for side in SIDES]
        self._shoulder_pitch_joints = [joint_index(f'{side}_shoulder_pitch') for side in SIDES]
        self._shoulder_abad_joints = [joint_index(f'{side}_shoulder_abad') for side in SIDES]
        self._kinematics = {}
        self._knot_functions = {}    # per sequence: knot_terms.KnotFunctionCache
        self._problems = {}
        self._plans = {}
        self._neighbours = {}   # problem key -> [Solution] of converged requests
        self._lock = threading.Lock()
        self.plan_cache = plan_cache
        self.warm_start = bool(warm_start)
        if kernel_cache is None:
            kernel_cache = KernelCache.from_environment()
        self.kernel_cache = kernel_cache or None
        # The models a plan depends on, for the disk cache's key.
        self._models_digest = state_digest(self.actuators, self.battery) if plan_cache else ''

    # ---- requests -------------------------------------------------------------------------

    def validate(self, motion, mode='aakd', parameter_names=(), parameter_values=(),
                 time_limit_s=0.0):
        """The MotionTask of a request; ValueError (what is wrong) if it cannot be served."""
        mode = (mode or 'aakd').lower()
        if mode not in MODES:
            raise ValueError(f'unknown mode {mode!r}; modes are {MODES}')
        if not isinstance(motion, str) or not motion:
            raise ValueError('motion is empty')
        limit = float(time_limit_s or 0.0)
        if not math.isfinite(limit) or limit < 0.0 or limit > 600.0:
            raise ValueError(f'time_limit_s = {limit} must be 0 (default) or in (0, 600] s')
        return self.library.task(motion, list(parameter_names), list(parameter_values)), mode

    def plan(self, motion, mode='aakd', parameter_names=(), parameter_values=(),
             time_limit_s=0.0, use_cache=True, start=None):
        """Plan a motion; ValueError for a request that cannot be served (see validate).

        start: None (from the stand pose) or a measured standing robot (base_position (3,),
        base_quat_xyzw (4,), joint_position (16,)) in any world frame: the plan starts from it,
        moved into the planner's frame (start_configuration)."""
        task, mode = self.validate(motion, mode, parameter_names, parameter_values,
                                   time_limit_s)
        if start is not None:
            task = replace(task, start_configuration=self.start_configuration(task, *start))
        limit = min(float(time_limit_s or 0.0) or self.settings.time_limit_s,
                    self.settings.time_limit_s)
        key = (task.key(), mode, self._settings_key())
        with self._lock:
            cached = self.cached(task, mode) if use_cache else None
            if cached is not None:
                return cached
            plan = self._solve(task, mode, limit)
            if plan.stats.success:
                self._remember(key, plan)
                if self.plan_cache is not None:
                    self.plan_cache.store(self._disk_key(task, mode), plan)
            return plan

    def start_configuration(self, task, base_position, base_quat_xyzw, joint_position):
        """q (22,) of knot 0 for a robot standing with this base pose and these joints (any
        world frame), as a tuple, in the planner's frame: turned about z and moved so that its
        feet's heading (stance.feet_heading) is +x and the centre of its contact points is the
        stand pose's, its lowest contact on the task's start surface. The phase manager's move
        of the plan (by the same two measures) takes it back to where the robot stands.
        ValueError for a pose or joints that are not a standing robot's numbers."""
        position = np.asarray(base_position, dtype=float).ravel()
        quat = np.asarray(base_quat_xyzw, dtype=float).ravel()
        joints = np.asarray(joint_position, dtype=float).ravel()
        for name, values, size in (('base position', position, 3),
                                   ('base orientation', quat, 4),
                                   ('joint positions', joints, NUM_JOINTS)):
            if values.size != size:
                raise ValueError(f'start {name}: {values.size} values, {size} expected')
            if not np.isfinite(values).all():
                raise ValueError(f'start {name}: not finite ({values.tolist()})')
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1.0) > 1e-3:
            raise ValueError(f'start base orientation: quaternion norm {norm:.4f}, not 1')
        lower = self.pin_model.lowerPositionLimit[7:]
        upper = self.pin_model.upperPositionLimit[7:]
        outside = np.maximum(lower - joints, joints - upper)
        if outside.max() > START_JOINT_LIMIT_SLACK:
            j = int(np.argmax(outside))
            raise ValueError(f'start joint {JOINT_NAMES[j]} = {joints[j]:.3f} rad is '
                             f'{outside[j]:.3f} rad outside its range [{lower[j]:.3f}, '
                             f'{upper[j]:.3f}]')
        joints = np.clip(joints, lower, upper)
        world_rot = quaternion_to_rotation(quat / norm)
        numeric = self.kinematics(task.sequence).numeric
        contacts_of = numeric['contacts']

        def configuration(base, rot):
            return np.concatenate([base, rotation_to_angles(task.sequence, rot), joints])

        points = np.array(contacts_of(configuration(position, world_rot))).reshape(NC, 3)
        heading = feet_heading(points)
        c, s_ = math.cos(-heading), math.sin(-heading)
        turn = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
        nominal = np.array(contacts_of(initial_configuration(numeric, task.start_surface)))
        nominal_centre = nominal.reshape(NC, 3).mean(axis=0)
        centre = points.mean(axis=0)
        base = turn @ (position - centre)
        base[:2] += nominal_centre[:2]
        q = configuration(base, turn @ world_rot)
        moved = np.array(contacts_of(q)).reshape(NC, 3)
        q[2] += task.start_surface - moved[:, 2].min()
        return tuple(float(v) for v in np.round(q, START_DIGITS))

    def cached(self, task, mode):
        """A cached plan of this request (stats.from_cache True), from memory or the disk
        cache, or None; never waits for a solve."""
        key = (task.key(), mode, self._settings_key())
        cached = self._plans.get(key)
        if cached is None and self.plan_cache is not None:
            cached = self.plan_cache.load(self._disk_key(task, mode))
            if cached is not None:
                self._remember(key, cached)
        if cached is None:
            return None
        return replace(cached, stats=replace(cached.stats, from_cache=True))

    def _remember(self, key, plan):
        if self.settings.cache_size > 0:
            if len(self._plans) >= self.settings.cache_size:
                self._plans.pop(next(iter(self._plans)))
            self._plans[key] = plan

    def _disk_key(self, task, mode):
        # repr(task): every field of the resolved motion (the library entry and parameters).
        return self.plan_cache.key(repr(task), mode, repr(self._settings_key()),
                                   self._models_digest)

    def _settings_key(self):
        s = self.settings
        return tuple(getattr(s, n) for n in PlannerSettings.scalar_names()) + tuple(
            sorted(s.weights.items()))

    # ---- building blocks ----------------------------------------------------------------

    def kinematics(self, sequence):
        if sequence not in self._kinematics:
            kin = RobotKinematics(sequence)
            kin.numeric = {'com': kin.com_function(), 'contacts': kin.contact_function(),
                           'cam': kin.cam_function()}
            self._kinematics[sequence] = kin
            self._knot_functions[sequence] = KnotFunctionCache()
        return self._kinematics[sequence]

    def warm_up(self):
        """Build every orientation sequence's robot model, its per-knot Functions and their
        derivative blocks (kernels loaded) now, so that a request's first build is only its
        NLP's assembly and IPOPT's set-up. Returns the seconds it took.

        A two-knot stance and flight with every optional term: the blocks are per knot, the
        same for every shape and motion of the sequence (knot_terms.KnotFunctionCache)."""
        start = time.perf_counter()
        sequences = sorted({self.library.task(name, [], []).sequence
                            for name in self.library.names()})
        for sequence in sequences:
            KinoDynamicProblem(self.kinematics(sequence), 2, 2, True, foot_approach=True,
                               knee_separation=True, arm_clearance=True,
                               forearm_floor=True,
                               flight_torque_cuts=True, stance_torque_cuts=True,
                               kernels=self.kernel_cache,
                               functions=self._knot_functions[sequence])
        return time.perf_counter() - start

    def problem_key(self, task, mode):
        """What a compiled NLP depends on: its shape, mode and solver options."""
        return (task.sequence, task.n_stance, task.n_flight, mode,
                float(self.settings.time_limit_s), task.max_touchdown_foot_speed is not None,
                task.min_flight_knee_separation is not None,
                task.arm_edge_clearance is not None, self.settings.solver_key())

    def problem(self, task, mode, time_limit_s=None, flight_torque_cuts=False,
                stance_torque_cuts=False):
        """Compiled KinoDynamicProblem for the task's shape (cached), and its build time;
        flight_torque_cuts, stance_torque_cuts: the shape with the flight's or the stance's
        torque cut rows (built on first need)."""
        time_limit_s = self.settings.time_limit_s
        foot_approach = task.max_touchdown_foot_speed is not None
        knee_separation = task.min_flight_knee_separation is not None
        arm_clearance = task.arm_edge_clearance is not None
        # From a measured start, a floor under the forearms in the stance: a back flip from a
        # landing's stance put one into it. The stand pose's plans keep them well clear
        # (test_planner checks each); the term, inactive there, would still move IPOPT's path
        # and so every one of those cached, campaign-checked plans.
        forearm_floor = task.start_configuration is not None
        key = self.problem_key(task, mode) + (bool(flight_torque_cuts), forearm_floor,
                                              bool(stance_torque_cuts))
        if key in self._problems:
            return self._problems[key], 0.0
        options = {'max_cpu_time': float(time_limit_s),
                   'max_iter': int(self.settings.max_iterations),
                   'tol': self.settings.tolerance,
                   'constr_viol_tol': self.settings.tolerance}
        problem = KinoDynamicProblem(self.kinematics(task.sequence), task.n_stance,
                                     task.n_flight, mode == 'aakd', options,
                                     foot_approach=foot_approach,
                                     knee_separation=knee_separation,
                                     arm_clearance=arm_clearance,
                                     forearm_floor=forearm_floor,
                                     flight_torque_cuts=flight_torque_cuts,
                                     stance_torque_cuts=stance_torque_cuts,
                                     kernels=self.kernel_cache,
                                     functions=self._knot_functions[task.sequence])
        self._problems[key] = problem
        return problem, problem.build_time_s

    def reference(self, task):
        kin = self.kinematics(task.sequence)
        return build_reference(task, kin.numeric, kin.mass)

    def linear_limits(self):
        return self.actuators.linear_torque_speed_limits(self.settings.planned_bus_voltage)

    def motion_setting(self, task, name):
        """A setting a motion may override in motions.yaml: the task's value, else the planner's."""
        value = getattr(task, name)
        return getattr(self.settings, name) if value is None else value

    def weights(self, task):
        """(n, NX) per-knot weights of eq. (8)."""
        row = np.zeros(lay.NX)
        for name, value in self.settings.weights.items():
            row[lay.SLICES[name]] = value
        w = np.tile(row, (task.n_knots, 1))
        w[-1, lay.SLICES['joint_position']] *= self.settings.terminal_posture_weight
        return w

    def bounds(self, task, x0, problem):
        """(lbx, ubx, lbg, ubg) of a task: schedule, terminal set, limits (forces in N)."""
        m = task.n_knots - 1
        big = 1e3
        lbx = np.full((m, lay.NX), -big)
        ubx = np.full((m, lay.NX), big)
        model = self.pin_model
        lin = self.linear_limits()
        vmax = np.asarray(lin.no_load_speed)
        joint_pos = lay.SLICES['joint_position']
        joint_vel = lay.SLICES['joint_velocity']
        lbx[:, joint_pos] = model.lowerPositionLimit[7:]
        ubx[:, joint_pos] = model.upperPositionLimit[7:]
        lbx[:, joint_vel] = -vmax
        ubx[:, joint_vel] = vmax
        orient = lay.SLICES['base_orientation']
        lbx[:, orient.start + 1:orient.stop] = -SECONDARY_ANGLE_BOUND
        ubx[:, orient.start + 1:orient.stop] = SECONDARY_ANGLE_BOUND
        c0 = x0[lay.C]
        fz_max = self.settings.max_contact_force
        fz_min = self.motion_setting(task, 'min_contact_force')
        for k in range(1, task.n_knots):
            row = k - 1
            if k <= task.n_stance:
                lbx[row, lay.C] = c0
                ubx[row, lay.C] = c0
                # Above the phase manager's torso-down line (fallen_height_m 0.30): without
                # it the table jump's crouch planned the base at 0.297 m.
                lbx[row, lay.SLICES['base_position'].start + 2] = (
                    task.start_surface + self.settings.min_stance_base_height)
                low, high = task.stance_rotation_range
                lbx[row, orient.start] = max(-big, low)
                ubx[row, orient.start] = min(big, high)
                for i in range(NC):
                    lbx[row, lay.F.start + 3 * i + 2] = fz_min
                    ubx[row, lay.F.start + 3 * i + 2] = fz_max
            else:
                lbx[row, lay.F] = 0.0
                ubx[row, lay.F] = 0.0
                # Ab/ad < 0 brings each foot toward the other (mirrored axes); the model has
                # no self-collision, so a floor keeps the legs from crossing in flight.
                for joint in self._hip_abad_joints:
                    lbx[row, joint_pos.start + joint] = max(
                        lbx[row, joint_pos.start + joint], -self.settings.max_flight_hip_adduction)
                for i in range(NC):
                    lbx[row, lay.C.start + 3 * i + 2] = min(0.0, task.landing_surface)
        if task.sagittal_symmetry:
            # A flip in the sagittal plane: no sideways motion, roll or yaw (the joints mirror,
            # the 'symmetry' group). Unconstrained, the back flip's optimum twisted (lift-off
            # momentum -1.3 / -0.8 kg m^2/s about x / z) and asked 1.19x the hip yaw's limit.
            # Within SYMMETRY_TOLERANCE, not exactly: the model's mass is not exactly mirrored
            # (its CoM sits 0.4 mm left of the mid-plane at a mirrored pose), so a flight that
            # must conserve its roll and yaw momentum with mirrored joints and no roll or yaw
            # at all has no solution (IPOPT: infeasible). Positions only: the continuity rows
            # set the rates (bounding those too made the constraints degenerate).
            # From a measured start (its feet where a landing left them, not mirrored) the
            # flight only, and the base's sideways place free: the mirror plane is the base's
            # own x-z plane, and holding it at the start's base y only slowed the solve down.
            held = slice(self._asymmetric_stance_knots(task), m)
            if task.start_configuration is None:
                base_y = lay.SLICES['base_position'].start + 1
                lbx[held, base_y] = x0[base_y] - SYMMETRY_TOLERANCE
                ubx[held, base_y] = x0[base_y] + SYMMETRY_TOLERANCE
            lbx[held, orient.start + 1:orient.stop] = -SYMMETRY_TOLERANCE
            ubx[held, orient.start + 1:orient.stop] = SYMMETRY_TOLERANCE
        # Terminal set X_term at the touchdown knot.
        last = m - 1
        lbx[last, orient.start] = task.rotation - task.rotation_tolerance
        ubx[last, orient.start] = task.rotation + task.rotation_tolerance
        lbx[last, lay.R.start + 2] = task.landing_surface + task.min_touchdown_com_height
        if task.max_touchdown_turn_rate is not None:
            # The main angle's rate: a back flip that touched down turning at 15 rad/s
            # (legs held still under a whipping torso) went on 100 deg past upright, its hip
            # pitch at the 68 N m peak and still losing.
            rate = lay.SLICES['base_angular_rate'].start
            lbx[last, rate] = -task.max_touchdown_turn_rate
            ubx[last, rate] = task.max_touchdown_turn_rate
        tol2 = task.secondary_angle_tolerance
        secondary = slice(orient.start + 1, orient.stop)
        lbx[last, secondary] = np.maximum(lbx[last, secondary], -tol2)
        ubx[last, secondary] = np.minimum(ubx[last, secondary], tol2)
        # Land in a stance, not a straddle: unbounded, the table jump and the flips touched
        # down with both hips at their 0.6 rad ab/ad limit (feet 0.7 m apart), the cheapest
        # way to a low touchdown CoM under the posture cost.
        for joint in self._hip_yaw_joints:
            lbx[last, joint_pos.start + joint] = -self.settings.touchdown_hip_yaw_limit
            ubx[last, joint_pos.start + joint] = self.settings.touchdown_hip_yaw_limit
        for joint in self._hip_abad_joints:
            lbx[last, joint_pos.start + joint] = -self.settings.max_flight_hip_adduction
            ubx[last, joint_pos.start + joint] = self.settings.touchdown_hip_abduction_limit
        if task.min_touchdown_shoulder_pitch is not None:
            for joint in self._shoulder_pitch_joints:
                lbx[last, joint_pos.start + joint] = max(lbx[last, joint_pos.start + joint],
                                                         task.min_touchdown_shoulder_pitch)
        if task.max_touchdown_shoulder_abad is not None:
            for joint in self._shoulder_abad_joints:
                ubx[last, joint_pos.start + joint] = min(ubx[last, joint_pos.start + joint],
                                                         task.max_touchdown_shoulder_abad)
        for i in range(NC):
            lbx[last, lay.C.start + 3 * i + 2] = task.landing_surface
            ubx[last, lay.C.start + 3 * i + 2] = task.landing_surface
            lbx[last, lay.C.start + 3 * i] = max(-big, task.landing_x_min)
            ubx[last, lay.C.start + 3 * i] = min(big, task.landing_x_max)
        scale = problem.force_scale
        lbx[:, lay.F] /= scale
        ubx[:, lay.F] /= scale
        lbg, ubg = [], []
        for name, _, size in problem.groups:
            if name in ('dynamics', 'kinematics', 'continuity'):
                lo, hi = np.zeros(size), np.zeros(size)
            elif name == 'joint_acceleration':
                a_max = self.settings.max_joint_acceleration
                lo, hi = np.full(size, -a_max), np.full(size, a_max)
            elif name == 'friction':
                lo, hi = np.full(size, -np.inf), np.zeros(size)
            elif name == 'forearm_height':
                lo = np.full(size, task.start_surface + self.settings.min_stance_forearm_height)
                hi = np.full(size, np.inf)
            elif name in ('clearance', 'arm_clearance'):
                lo, hi = np.zeros(size), np.full(size, np.inf)
            elif name == 'symmetry':
                width = SYMMETRY_TOLERANCE if task.sagittal_symmetry else np.inf
                lo, hi = np.full(size, -width), np.full(size, width)
                free = self._unmirrored_knots(task) * (size // m)
                lo[:free], hi[:free] = -np.inf, np.inf
            elif name == 'knee_height':
                floor = task.min_touchdown_knee_height
                lo = np.full(size, task.landing_surface + floor if floor > 0.0 else -np.inf)
                hi = np.full(size, np.inf)
            elif name == 'foot_approach':
                speed = task.max_touchdown_foot_speed
                lo, hi = np.full(size, -speed), np.full(size, speed)
            elif name == 'knee_separation':
                lo = np.full(size, task.min_flight_knee_separation)
                hi = np.full(size, np.inf)
            elif name == 'foot_separation':
                lo = np.full(size, self.motion_setting(task, 'min_flight_foot_separation'))
                hi = np.full(size, np.inf)
            elif name == 'torque':
                legs = list(leg_joint_order())
                margin = self.motion_setting(task, 'torque_margin')
                peak = margin * np.asarray(lin.peak_torque)[legs]
                intercept = margin * np.asarray(lin.intercept)[legs]
                per_knot_hi = np.concatenate([peak, intercept])
                hi = np.tile(per_knot_hi, size // 20)
                lo = -hi
            elif name == 'landing_spot':
                start = x0[lay.C].reshape(NC, 3)[:, :2].mean(axis=0)
                centre = start + np.asarray(task.displacement)
                tolerance = np.asarray(task.displacement_tolerance)
                lo, hi = centre - tolerance, centre + tolerance
            elif name in ('flight_torque', 'stance_torque'):
                # Free until a cut holds a knot (Planner._cut_torques).
                lo, hi = np.full(size, -np.inf), np.full(size, np.inf)
            elif name == 'capture_point_over_feet':
                lo = np.full(size, -task.capture_point_over_feet)
                hi = np.full(size, task.capture_point_over_feet)
            else:
                raise AssertionError(name)
            lbg.append(lo)
            ubg.append(hi)
        return (lbx.ravel(), ubx.ravel(), np.concatenate(lbg), np.concatenate(ubg))

    @staticmethod
    def _asymmetric_stance_knots(task):
        """Decision knots (from knot 1) a sagittally symmetric motion is free to roll, yaw
        and move sideways: its stance from a measured start, none from the stand pose."""
        return task.n_stance if task.start_configuration is not None else 0

    @staticmethod
    def _unmirrored_knots(task):
        """Decision knots (from knot 1) whose joints need not mirror: none from the stand
        pose; from a measured start its stance and the first half of its flight.

        The feet leave a landing's stance staggered, and mirroring them within one knot asks
        more than the joint acceleration bound (the back flip from two spins' stance: IPOPT
        infeasible). Unmirrored to touchdown, that flip flew twisted, with roll and yaw
        momentum from lift-off, and fell on a leg. The flight conserves its momentum,
        so a mirrored second half holds the whole flight to the mirror's roll and yaw
        momentum, and half a flight (0.2 s) is time enough to bring the feet together."""
        if task.start_configuration is None:
            return 0
        return task.n_stance + task.n_flight // 2

    # ---- the solve ----------------------------------------------------------------------

    def _solve(self, task, mode, time_limit_s):
        problem, build_time = self.problem(task, mode, time_limit_s)
        kin = self.kinematics(task.sequence)
        ref = self.reference(task)
        x0 = ref[0].copy()
        x0[lay.Q] = start_configuration(task, kin.numeric)
        if task.start_configuration is not None:
            # A measured start: its own CoM and contact points (the reference's knot 0 is the
            # stand pose's flexion placed over them).
            x0[lay.R] = np.array(kin.numeric['com'](x0[lay.Q])).ravel()
            x0[lay.C] = np.array(kin.numeric['contacts'](x0[lay.Q])).ravel()
        weights = self.weights(task)
        lin = self.linear_limits()
        slope = np.asarray(lin.slope)[list(leg_joint_order())]
        pack = (task, x0, ref, weights, self.motion_setting(task, 'friction_coefficient'), slope,
                self.settings.acceleration_smoothing)
        params = problem.pack_parameters(*pack)
        lbx, ubx, lbg, ubg = self.bounds(task, x0, problem)
        shape = self.problem_key(task, mode)
        values = self._parameter_vector(task)
        # From a measured start too, the stand pose's solution with its multipliers: knot 0
        # moves, the rest of the problem is the one it solved (its lam_g is mapped onto this
        # problem's constraint groups; the measured start's forearm floor starts at zero).
        measured = task.start_configuration is not None
        neighbour = (self._nearest(shape, task.motion, values, same=measured)
                     if self.warm_start else None)
        multipliers = neighbour is not None
        if multipliers:
            # Built once per problem on first use: a build, not part of this solve's time.
            build_time += problem.build_warm_solver()
        start = time.perf_counter()
        cpu_start = time.process_time()
        deadline = cpu_start + float(time_limit_s)     # CPU time (DeadlineCallback)
        warm_from = None
        iterations = 0
        if multipliers:
            # A warm start that converges does so in a fraction of a cold solve's iterations;
            # one that wanders is no better than the reference: it gets half the time, the
            # cold solve that follows it the rest.
            problem.deadline.deadline = cpu_start + WARM_START_TIME_SHARE * float(time_limit_s)
            solver = problem.warm_solver
            # A measured start's bounds (its contact points) are not the neighbour's.
            guess = np.clip(neighbour.x, lbx, ubx) if measured else neighbour.x
            sol = solver(x0=guess, lam_x0=neighbour.lam_x,
                         lam_g0=group_multipliers(problem.groups, neighbour),
                         p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            iterations = int(solver.stats().get('iter_count', 0))
            if solver.stats().get('success', False):
                warm_from = neighbour.parameters
            elif not measured:
                neighbour = None    # solved again from the reference, as a new request is
        if warm_from is None:
            problem.deadline.deadline = deadline
            solver = problem.solver
            reference_guess = np.clip(problem._scale_knots(ref[1:]).ravel(), lbx, ubx)
            if neighbour is not None:
                guess, warm_from = np.clip(neighbour.x, lbx, ubx), neighbour.parameters
            else:
                guess = reference_guess
            sol = solver(x0=guess, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            iterations += int(solver.stats().get('iter_count', 0))
            first = solver.stats()
            if (neighbour is not None and not first.get('success', False)
                    and first.get('return_status') not in OUT_OF_TIME_STATUSES):
                # From the neighbour's guess IPOPT can end in a point it calls infeasible (a
                # back flip from a back flip's landing stance, in the graph: 252 iterations)
                # where the reference's guess converges: the rest of the time for that.
                warm_from = None
                sol = solver(x0=reference_guess, p=params, lbx=lbx, ubx=ubx, lbg=lbg,
                             ubg=ubg)
                iterations += int(solver.stats().get('iter_count', 0))
        status, success = self._status(solver, time_limit_s)
        if success and task.start_configuration is None:
            # A measured start is one robot's one stance: not a neighbour worth keeping.
            self._remember_solution(shape, task, values, sol, problem)
        plan = self._plan_of(task, mode, problem, sol, params, lbg, ubg, x0, ref, weights)
        rounds = 0
        if success and mode == 'aakd' and self._knots_over(plan).size:
            plan, status, success, rounds, more, cut_build = self._cut_torques(
                task, plan, sol, pack, deadline, time_limit_s)
            iterations += more
            build_time += cut_build
        else:
            cut_build = 0.0
        elapsed = time.perf_counter() - start - cut_build
        stats = plan.stats
        stats.success, stats.solver_status = success, status
        stats.solve_time_s, stats.solve_cpu_time_s = elapsed, time.process_time() - cpu_start
        stats.warm_started_from, stats.iterations = warm_from, iterations
        stats.build_time_s, stats.torque_cut_rounds = build_time, rounds
        if stats.max_dynamics_residual > self.settings.residual_tolerance and success:
            stats.success = False
            stats.solver_status = (f'{status} (dynamics gap '
                                   f'{stats.max_dynamics_residual:.2e} too large)')
        elif success:
            over = actuator_limit_failure(mode, plan.exact_torque_ratio, plan.time)
            if over:
                stats.success = False
                stats.solver_status = f'{status} ({over})'
        else:
            stats.solver_status = f'{status}{self._gap_report(task, plan)}'
        return plan

    def _gap_report(self, task, plan):
        """Where a failed solve's constraints are furthest from holding, for its status
        ('' when they all hold to the solver's tolerance)."""
        group, gap, knot = plan.stats.largest_gap
        if gap <= self.settings.tolerance:
            return ''
        phase = ('the last stance knot' if knot == task.n_stance else
                 'stance' if knot < task.n_stance else
                 'the touchdown knot' if knot == task.n_knots - 1 else 'flight')
        return (f' (largest gap: {group} {gap:.3g} at knot {knot} of {task.n_knots - 1}, '
                f't = {knot * task.dt:.3f} s, {phase})')

    @staticmethod
    def _status(solver, time_limit_s):
        """(IPOPT's return status as the service reports it, success) of the last solve."""
        stats = solver.stats()
        status = str(stats.get('return_status', 'unknown'))
        if status == 'User_Requested_Stop':
            status = f'Maximum_CpuTime_Exceeded (request limit {time_limit_s:g} s of CPU)'
        elif status in ('Maximum_WallTime_Exceeded', 'Maximum_CpuTime_Exceeded'):
            status = f'{status} (limit {time_limit_s:g} s of CPU)'
        return status, bool(stats.get('success', False)) and status in SUCCESS_STATUSES

    def _plan_of(self, task, mode, problem, sol, params, lbg, ubg, x0, ref, weights):
        """The MotionPlan of a solution, exact-checked, with its residuals and cost terms."""
        v = np.array(sol['x']).ravel()
        knots = np.vstack([x0, v.reshape(-1, lay.NX)])
        knots[1:, lay.F] *= problem.force_scale
        g = np.array(problem._residual_fn(v, params)).ravel()
        violation = np.maximum(np.maximum(lbg - g, g - ubg), 0.0)
        residuals = {}
        for name, offset, size in problem.groups:
            residuals[name] = float(violation[offset:offset + size].max()) if size else 0.0
        tracking, smoothing = (float(c) for c in problem._cost_terms_fn(v, params))
        cost_terms = self._cost_terms(knots, ref, weights)
        cost_terms['acceleration_smoothing'] = smoothing
        cost_terms['total'] = tracking + smoothing
        group, gap, decision_knot = problem.worst_row(violation)
        stats = PlanStats(
            success=False, solver_status='', solve_time_s=0.0,
            largest_gap=(group, gap, decision_knot + 1),
            max_dynamics_residual=max(residuals['dynamics'], residuals['continuity'],
                                      residuals['kinematics']),
            residuals=residuals, cost_terms=cost_terms,
            planned_bus_voltage=self.settings.planned_bus_voltage)
        plan = self._make_plan(task, mode, knots, stats)
        self._exact_check(plan)
        plan.stats.terminal_error = self.terminal_error(task, plan)
        plan.knots = knots
        return plan

    # ---- torque cuts ----------------------------------------------------------------------

    @staticmethod
    def _knots_over(plan):
        """The decision knots (plan indices; knot 0 is the given start) where a joint's exact
        torque leaves the model."""
        over = np.flatnonzero(plan.exact_torque_ratio.max(axis=1) > ACTUATOR_LIMIT_RATIO)
        return over[over > 0]

    def _cut_torques(self, task, plan, sol, pack, deadline, time_limit_s):
        """Re-solve an AAKD plan that leaves the actuator model at some knot.

        Eq. (14) bounds the stance by the contact forces' torque alone (the exact check adds
        the legs' own inertia: a forward jump from a back flip's wide landing stance, 1.08x);
        in flight the joint torques are only the inertial and gyroscopic ones (a leg closing
        while the torso turns at 16 rad/s). At each knot over the limit, the exact check is
        linearised at the solution (a cut: flight_torque_function, stance_torque_function)
        and bounded to TORQUE_CUT_FRACTION of the model's interval at that knot's speed and
        bus voltage; IPOPT restarts from the solution, and the cuts are linearised again at
        the new one, until the exact check passes or TORQUE_CUT_ROUNDS re-solves are spent.
        The stance's cut rows are in the problem only once a stance knot needs one.
        Returns (plan, status, success, rounds, iterations, build time of the cut problems).
        """
        ns = task.n_stance
        cuts = {'flight_torque': np.zeros((FLIGHT_TORQUE_CUT_SIZE, task.n_flight)),
                'stance_torque': np.zeros((STANCE_TORQUE_CUT_SIZE, ns))}
        cut_knots = set()
        problem, build_time = None, 0.0
        rounds = iterations = 0
        status, success = 'Solve_Succeeded', True
        x, lam_x = np.array(sol['x']).ravel(), np.array(sol['lam_x']).ravel()
        lam_g = np.array(sol['lam_g']).ravel()
        best = plan
        while rounds < TORQUE_CUT_ROUNDS and time.process_time() < deadline:
            over = self._knots_over(plan)
            if not over.size:
                break
            cut_knots.update(int(k) for k in over)
            stance = min(cut_knots) <= ns
            if problem is None or (stance and not problem.stance_torque_cuts):
                problem, built = self.problem(task, plan.mode, time_limit_s,
                                              flight_torque_cuts=True, stance_torque_cuts=stance)
                build_time += built + problem.build_warm_solver()  # every round restarts warm
                lbx, ubx, lbg, ubg = self.bounds(task, pack[1], problem)
                # The cut rows come last: a solution with fewer of them is this g's prefix.
                lam_g = np.concatenate([lam_g, np.zeros(lbg.size - lam_g.size)])
            offsets = {name: offset for name, offset, _ in problem.groups}
            lo, hi = lbg.copy(), ubg.copy()
            for knot in sorted(cut_knots):
                name, column = (('stance_torque', knot - 1) if knot <= ns
                                else ('flight_torque', knot - ns - 1))
                tau_min, tau_max, offset_gain = self._torque_cut(task, plan, knot)
                cuts[name][:, column] = offset_gain
                first = offsets[name] + NUM_JOINTS * column
                lo[first:first + NUM_JOINTS] = TORQUE_CUT_FRACTION * tau_min
                hi[first:first + NUM_JOINTS] = TORQUE_CUT_FRACTION * tau_max
            params = problem.pack_parameters(*pack, flight_torque_cut=cuts['flight_torque'],
                                             stance_torque_cut=cuts['stance_torque'])
            problem.deadline.deadline = deadline
            solver = problem.warm_solver
            sol = solver(x0=x, lam_x0=lam_x, lam_g0=lam_g, p=params, lbx=lbx, ubx=ubx,
                         lbg=lo, ubg=hi)
            rounds += 1
            iterations += int(solver.stats().get('iter_count', 0))
            status, success = self._status(solver, time_limit_s)
            if not success:
                break
            x, lam_x = np.array(sol['x']).ravel(), np.array(sol['lam_x']).ravel()
            lam_g = np.array(sol['lam_g']).ravel()
            plan = self._plan_of(task, plan.mode, problem, sol, params, lo, hi, pack[1],
                                 pack[2], pack[3])
            best = plan
        return best, status, success, rounds, iterations, build_time

    def _torque_cut(self, task, plan, knot):
        """(tau_min, tau_max, cut column) of a knot: the model's interval at the knot's joint
        speeds and bus voltage, and the exact torque linearised (forward differences) in the
        columns of flight_torque_function, or of stance_torque_function for a stance knot."""
        knots = plan.knots
        kin = self.kinematics(task.sequence)
        stance = knot <= task.n_stance

        def exact(prev, current):
            return self._pair_torque(kin, task.sequence, task.dt, prev, current)

        prev, current = knots[knot - 1], knots[knot]
        # (moves the previous knot, index in X_k) of each column, in the cut function's order
        moved = [(False, lay.Q.start + i) for i in range(lay.Q.stop - lay.Q.start)]
        moved += [(False, lay.QD.start + i) for i in range(lay.QD.stop - lay.QD.start)]
        moved += [(True, lay.QD.start + i) for i in range(lay.QD.stop - lay.QD.start)]
        if stance:
            moved += [(False, lay.F.start + i) for i in range(lay.F.stop - lay.F.start)]
        assert len(moved) == (STANCE_TORQUE_COLUMNS if stance else FLIGHT_TORQUE_COLUMNS)
        columns = np.array([(prev if in_prev else current)[index] for in_prev, index in moved])
        tau = exact(prev, current)
        gain = np.zeros((NUM_JOINTS, len(moved)))
        for i, (in_prev, index) in enumerate(moved):
            p, c = prev.copy(), current.copy()
            (p if in_prev else c)[index] += TORQUE_CUT_STEP
            gain[:, i] = (exact(p, c) - tau) / TORQUE_CUT_STEP
        bus = self._knot_bus_voltage(plan, knot)
        tau_min, tau_max = self.actuators.torque_limits(plan.joint_velocity[knot], bus)
        return tau_min, tau_max, np.concatenate([tau - gain @ columns, gain.ravel(order='F')])

    def _knot_bus_voltage(self, plan, knot):
        _, buses = torque_ratios(self.actuators, self.battery, plan.joint_velocity[knot:knot + 1],
                                 plan.exact_joint_torque[knot:knot + 1])
        return float(buses[0])

    def _pair_torque(self, kin, sequence, dt, prev, current):
        """Exact eq. (13) joint torques of a knot from it and its predecessor (NLP knots)."""
        knots = np.vstack([prev, current])
        _, rotations, quaternions, omegas = orientation_arrays(kin, sequence, knots)
        arrays = {
            'base_position': knots[:, lay.SLICES['base_position']],
            'base_orientation': quaternions, 'rotation': rotations,
            'joint_position': knots[:, lay.SLICES['joint_position']],
            'base_linear_velocity': knots[:, lay.SLICES['base_velocity']],
            'base_angular_velocity': omegas,
            'joint_velocity': knots[:, lay.SLICES['joint_velocity']],
            'contact_force': knots[:, lay.F].reshape(2, NC, 3)}
        return exact_generalized_forces(self.pin_model, self._pin_data, arrays, dt)[1, 6:]

    # ---- warm starts ---------------------------------------------------------------------

    def _parameter_vector(self, task):
        """The request's parameters, each as a fraction of its documented range."""
        spec = self.library.spec(task.motion)
        out = {}
        for name, value in task.parameters.items():
            pspec = spec.parameters[name]
            width = pspec.maximum - pspec.minimum
            out[name] = (value - pspec.minimum) / width if width > 0 else 0.0
        return out

    def _nearest(self, shape, motion, values, same=False):
        """The converged solution of this NLP shape nearest to values (same motion), or None
        when there is none or the nearest is this very request (solved cold, as a repeat must
        give the same plan), unless same (a measured start: the request's own solution from
        the stand pose is the nearest there is)."""
        best, best_distance = None, math.inf
        for solution in self._stored_solutions(shape):
            if solution.motion != motion or set(solution.values) != set(values):
                continue
            distance = math.sqrt(sum((solution.values[k] - v) ** 2 for k, v in values.items()))
            if distance < best_distance:
                best, best_distance = solution, distance
        return best if best is not None and (same or best_distance > 0.0) else None

    def _neighbour_key(self, shape):
        return self.plan_cache.key('warm-start', repr(shape), repr(self._settings_key()),
                                   self._models_digest)

    def _stored_solutions(self, shape):
        if shape not in self._neighbours:
            stored = None
            if self.plan_cache is not None:
                stored = self.plan_cache.load(self._neighbour_key(shape))
            self._neighbours[shape] = list(stored) if isinstance(stored, list) else []
        return self._neighbours[shape]

    def _remember_solution(self, shape, task, values, sol, problem):
        solutions = self._stored_solutions(shape)
        solutions[:] = [s for s in solutions
                        if not (s.motion == task.motion and s.values == values)]
        solutions.append(Solution(task.motion, dict(values), dict(task.parameters),
                                  np.array(sol['x']).ravel(), np.array(sol['lam_x']).ravel(),
                                  np.array(sol['lam_g']).ravel(), tuple(problem.groups)))
        del solutions[:-NEIGHBOURS_KEPT]
        if self.plan_cache is not None:
            self.plan_cache.store(self._neighbour_key(shape), solutions)

    @staticmethod
    def _cost_terms(knots, ref, weights):
        terms = {}
        err = (knots - ref) ** 2 * weights
        for name, _ in lay.BLOCKS:
            terms[name] = float(err[1:, lay.SLICES[name]].sum())
        return terms

    def _make_plan(self, task, mode, knots, stats):
        kin = self.kinematics(task.sequence)
        n = len(knots)
        angles, rotations, quats, omegas = orientation_arrays(kin, task.sequence, knots)
        in_contact = np.zeros((n, NC), dtype=bool)
        in_contact[:task.n_stance + 1] = True
        axis = np.array(main_axis_vector(task.sequence))
        mid = task.n_stance + max(1, task.n_flight // 2)
        # The landing's orientation (the landing MPC's set-point): the touchdown's, turned on
        # by the landing turn. Held at the touchdown's, a flip's landing fought the last
        # 0.2 rad of its turn and the robot stood leaning 0.25 rad the wrong way.
        landing_angles = angles[-1].copy()
        landing_angles[task.sequence.index(task.main_axis)] += task.landing_turn
        landing_orientation = rotation_to_quaternion_xyzw(
            rotation_matrix(task.sequence, landing_angles))
        plan = MotionPlan(
            motion=task.motion, mode=mode, parameters=dict(task.parameters), scene=task.scene,
            scene_height=task.scene_height, dt=task.dt, orientation_sequence=task.sequence,
            time=np.arange(n) * task.dt,
            base_position=knots[:, lay.SLICES['base_position']].copy(),
            base_orientation=quats, base_angles=angles.copy(),
            base_linear_velocity=knots[:, lay.SLICES['base_velocity']].copy(),
            base_angular_velocity=omegas,
            joint_position=knots[:, lay.SLICES['joint_position']].copy(),
            joint_velocity=knots[:, lay.SLICES['joint_velocity']].copy(),
            com_position=knots[:, lay.R].copy(), com_velocity=knots[:, lay.RD].copy(),
            com_acceleration=knots[:, lay.RDD].copy(), cam=knots[:, lay.H].copy(),
            cam_rate=knots[:, lay.HD].copy(),
            contact_position=knots[:, lay.C].reshape(n, NC, 3).copy(),
            contact_force=knots[:, lay.F].reshape(n, NC, 3).copy(),
            in_contact=in_contact, liftoff_time=task.liftoff_time,
            touchdown_time=task.touchdown_time,
            flight_joint_position=knots[mid, lay.SLICES['joint_position']].copy(),
            landing_joint_position=knots[-1, lay.SLICES['joint_position']].copy(),
            landing_base_orientation=landing_orientation,
            landing_com_position=knots[-1, lay.R].copy(),
            target_rotation=task.rotation, target_axis=axis,
            exact_joint_torque=np.zeros((n, NUM_JOINTS)), stats=stats,
            flight_corrections=tuple(task.flight_corrections),
            measured_start=task.start_configuration is not None)
        plan._rotations = rotations
        return plan

    def _exact_check(self, plan):
        arrays = {'base_position': plan.base_position, 'base_orientation': plan.base_orientation,
                  'rotation': plan._rotations, 'joint_position': plan.joint_position,
                  'base_linear_velocity': plan.base_linear_velocity,
                  'base_angular_velocity': plan.base_angular_velocity,
                  'joint_velocity': plan.joint_velocity, 'contact_force': plan.contact_force}
        generalized = exact_generalized_forces(self.pin_model, self._pin_data, arrays, plan.dt)
        plan.exact_joint_torque = generalized[:, 6:]
        ratios, buses = torque_ratios(self.actuators, self.battery, plan.joint_velocity,
                                      plan.exact_joint_torque)
        plan.exact_torque_ratio = ratios
        plan.stats.max_torque_ratio_per_joint = ratios.max(axis=0)
        plan.stats.max_torque_ratio = float(ratios.max())
        plan.stats.min_check_bus_voltage = float(buses.min())
        plan.stats.max_base_wrench_residual = float(np.abs(generalized[:, :6]).max())

    @staticmethod
    def terminal_error(task, plan):
        """Terminal-set errors of a plan at touchdown (0 inside the set)."""
        angles = plan.base_angles[-1]
        contacts = plan.contact_position[-1]
        spot = contacts[:, :2].mean(axis=0) - plan.contact_position[0][:, :2].mean(axis=0)
        return {
            'rotation': float(angles[0] - task.rotation),
            'secondary_angles': float(np.abs(angles[1:]).max()),
            'displacement_x': float(spot[0] - task.displacement[0]),
            'displacement_y': float(spot[1] - task.displacement[1]),
            'contact_height': float(np.abs(contacts[:, 2] - task.landing_surface).max()),
        }


__all__ = ['CONTACT_NAMES', 'MODES', 'Planner', 'PlannerSettings']
