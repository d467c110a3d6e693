"""The kino-dynamic trajectory optimisation of eq. (6)-(12), with the AAKD constraint of eq. (14).

One ``KinoDynamicProblem`` is compiled per (orientation sequence, stance knots, flight knots,
mode); everything that changes between requests (dt, the reference, the weights, the terminal
set, the surfaces, mu, the torque-speed lines) is an NLP parameter or a bound, so a second
request of the same shape only re-solves. Per knot, small SX casadi.Functions (expanded) are
``map``-ped over the knots; IPOPT (MUMPS) gets the exact, sparse Hessian.

Decision variables: the knots k = 1..N of X_k (layout.py); knot 0 is the standing start, a
parameter (at rest, so its forces affect nothing under backward Euler).

Constraints (every knot unless stated):
  dynamics   (eq. 9)  rdd - sum f / m - g = 0;  hd - sum (c_i - r) x f_i = 0;  h - A_CAM(q) qd = 0
  kinematics (eq. 10) r - CoM(q) = 0;  c_i - FK_i(q) = 0
  continuity          backward Euler: q_k = q_{k-1} + dt qd_k, r, rd (with rdd), h (with hd); in
                      flight the CoM position by the trapezoid r_k = r_{k-1} + dt (rd_{k-1} +
                      rd_k) / 2, exact for the ballistic -g: backward Euler there asks for
                      g dt / 2 = 0.12 m/s more lift-off speed than the flight needs (a 0.4 s
                      spin flight became 0.44 s, its apex 6 cm higher). Not in stance: with
                      forces the trapezoid's alternating-force mode is invisible at the knots
  friction   (eq. 11) |f_x|, |f_y| <= mu f_z (four-sided pyramid), f_z >= 0 (bounds)
  stance     (eq. 11) c_i fixed at its start position, on the start surface (bounds); (not in
                      the paper) optionally (from a measured start) the forearms' cylinders
                      above the start surface by a margin ('forearm_height')
  flight     (eq. 12) f = 0 (bounds); c_z >= gamma(c_x) (ground / box, smooth step); (not in
                      the paper) left toe / heel >= a minimum base-frame y distance from the
                      right ones (the legs collide in the sim); optionally (per motion)
                      the forearms' cylinders clear of the box by a margin before the
                      touchdown knot ('arm_clearance')
  joints              URDF position limits, |qd_j| <= no-load speed (bounds), and (not in the
                      paper) |qdd_j| <= a_max, a linear bound on the backward difference that
                      keeps the inertial torques eq. (14) neglects within the torque margin
  terminal            main angle = target +- tol, other angles +- tol2, CoM box, contacts on the
                      landing surface (past the box edge), hip yaw and ab/ad within a landing
                      stance box (bounds), mean contact xy (the landing spot)
                      in the motion's box, and the capture point r + s v sqrt(h / g) of the
                      momentum about the feet (v = L_c / (m h), the vertical fall's moment
                      included; h: the reference's touchdown CoM height) at its place from
                      the feet (a flip's: short of the turn); optionally (per motion) the
                      knee joints above a height over the landing surface, the main angle's
                      rate under a bound, and (not in the paper) the contact points' velocity
                      relative to the CoM over the flight's last FOOT_APPROACH_KNOTS knot
                      intervals under a bound (the 'foot_approach' group, built only for the
                      problems of motions that set it)
  AAKD       (eq. 14) per stance knot, |tau| <= margin peak, |tau + slope qd| <= margin
                      intercept, tau the partially linearised -S J_c^T f (kinematics.py)
  flight torque       (not in the paper; only in the problems built with flight_torque_cuts)
                      per flight knot, the exact eq. (13) torque linearised at an earlier
                      solution (offset + gain [q; qd; qd_prev], NLP parameters), within
                      bounds the planner sets at the knots it cuts (planner.py)
  stance torque       (not in the paper; only in the problems built with stance_torque_cuts)
                      the same per stance knot, with the contact forces' columns
                      (offset + gain [q; qd; qd_prev; f]): eq. (14)'s torque leaves out the
                      legs' own inertia, which the exact check does not
Cost (eq. 8): sum_k ||X_ref,k - X_k||^2_Q as named terms (one per block of X_k), plus a
documented extra term 'acceleration_smoothing' (||(qd_k - qd_{k-1}) / dt||^2, small weight)
that keeps the inertial torques eq. (14) neglects small.
"""

import time
from dataclasses import dataclass

import casadi as cs
import numpy as np

from humanoid_planner import layout as lay
from humanoid_description.joints import CONTACT_NAMES, JOINT_NAMES
from humanoid_description.model import link_collision_cylinder

from humanoid_planner.kinematics import NC, NJ, NQ, leg_joint_order
from humanoid_planner.knot_terms import KnotFunctionCache, KnotTerm, structured_derivatives

FORCE_SCALE_FRACTION = 0.25  # force variables in units of a quarter of the body weight
CLEARANCE_WIDTH = 0.01       # m, width of the smooth box edge of gamma (eq. 12)
# m, the box is treated as this much wider and higher, for the contact points (toe, heel): the
# toe's collision box reaches 4 cm past the toe point (the heel's 3 cm behind the heel point),
# the smooth step reaches 95 % of the box height 3 CLEARANCE_WIDTH past its middle, clearance
# holds at the knots only, 25 ms apart (2.5 cm of foot travel at the table jump's 1 m/s), and
# the flight PD lags the plan by ~10 ms: 4 + 3 + 2.5 = 10 cm. With 2 cm and no height margin
# the toe box clipped the table's edge (a pitch impulse of 1.5 rad/s, landed nose-down, fell).
CLEARANCE_OFFSET = 0.10
CLEARANCE_HEIGHT_MARGIN = 0.02
LEFT_TOE, LEFT_HEEL, RIGHT_TOE, RIGHT_HEEL = (
    CONTACT_NAMES.index(name) for name in ('left_toe', 'left_heel', 'right_toe', 'right_heel'))
MIRRORED_JOINTS = tuple((JOINT_NAMES.index(name), JOINT_NAMES.index('right_' + name[5:]))
                        for name in JOINT_NAMES if name.startswith('left_'))
# URDF links whose origin is the knee joint (the touchdown knee-height bound).
KNEE_FRAMES = ('left_lower_leg', 'right_lower_leg')
# Forearm links (their URDF cylinder collisions) that a motion's arm_edge_clearance keeps off
# the box: checked at the cylinder's two ends and its middle, each inflated by the radius.
FOREARM_LINKS = ('left_lower_arm', 'right_lower_arm')
FOREARM_AXIS_FRACTIONS = (-0.5, 0.0, 0.5)
# Knot intervals before touchdown over which a motion's max_touchdown_foot_speed holds: the last
# two (30-50 ms), the time the flight's joint PD needs to follow a leg that stops moving.
FOOT_APPROACH_KNOTS = 2
# The exact eq. (13) torque of a flight knot is a function of its q and qd and the previous
# knot's qd (no forces; the backward difference gives the accelerations): a flight-torque cut,
# the exact check linearised at a solution, is an offset and a gain on these columns.
FLIGHT_TORQUE_COLUMNS = 3 * NQ
FLIGHT_TORQUE_CUT_SIZE = NJ * (1 + FLIGHT_TORQUE_COLUMNS)   # per knot: offset, then the gain
# In stance the exact torque is also linear in the knot's contact forces (-S J_c^T f): a
# stance-torque cut has their columns (in N) after the flight cut's.
STANCE_TORQUE_COLUMNS = FLIGHT_TORQUE_COLUMNS + 3 * NC
STANCE_TORQUE_CUT_SIZE = NJ * (1 + STANCE_TORQUE_COLUMNS)
SECONDARY_ANGLE_BOUND = 1.0  # rad: keeps the parameterisation away from its singularity (pi/2)
# IPOPT from a neighbouring request's solution: its multipliers taken as they are, the barrier
# started near where that solve ended (mu 1e-4 against the cold 0.1) and the bound pushes
# small, so the start is not pushed back into the interior it had converged out of.
WARM_START_OPTIONS = {'warm_start_init_point': 'yes', 'mu_init': 1e-4,
                      'warm_start_bound_push': 1e-6, 'warm_start_bound_frac': 1e-6,
                      'warm_start_slack_bound_push': 1e-6,
                      'warm_start_slack_bound_frac': 1e-6,
                      'warm_start_mult_bound_push': 1e-6}


@dataclass
class SolveOutcome:
    """Raw result of one IPOPT solve."""

    knots: np.ndarray          # (n_knots, NX), forces in N, knot 0 the start
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    objective: float
    cost_terms: dict
    max_dynamics_residual: float
    residuals: dict


class DeadlineCallback(cs.Callback):
    """IPOPT iteration callback that stops the solve once a CPU-time deadline has passed.

    The compiled solver carries the node's default time limit as IPOPT's max_cpu_time; a
    request with a shorter limit sets ``deadline`` (a time.process_time() value) and IPOPT then
    returns User_Requested_Stop, which the planner reports as a time-out. CPU time, not wall
    time: in the running graph the planner shares its CPU with the recorder, the MPC and the
    phase manager, and a limit on wall time made a plan's success depend on that load.
    """

    def __init__(self, nx, ng, n_params):
        cs.Callback.__init__(self)
        self.deadline = float('inf')
        self._dims = {'x': (nx, 1), 'f': (1, 1), 'g': (ng, 1), 'lam_x': (nx, 1),
                      'lam_g': (ng, 1), 'lam_p': (n_params, 1)}
        self.construct('deadline', {})

    def get_n_in(self):
        return cs.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return cs.nlpsol_out(i)

    def get_name_out(self, i):
        return 'ret'

    def get_sparsity_in(self, i):
        rows, cols = self._dims[cs.nlpsol_out(i)]
        return cs.Sparsity.dense(rows, cols)

    def eval(self, arg):
        return [1 if time.process_time() > self.deadline else 0]


def _sigmoid(x):
    return 1.0 / (1.0 + cs.exp(-x))


def _box_step(x, edge, box_top, offsets):
    """gamma of eq. (12): box_top past edge, 0 before it, a sigmoid CLEARANCE_WIDTH wide whose
    middle is moved out by the sum of offsets (added in their order, then x - edge first)."""
    shift = x - edge
    for offset in offsets:
        shift = shift + offset
    return box_top * _sigmoid(shift / CLEARANCE_WIDTH)


def forearm_clearance_function(kinematics):
    """g(x, edge, height, clearance) >= 0: the forearms clear of the scene's box (x past edge,
    under height; none when height is 0), as the feet's ground_clearance with the box inflated
    by each cylinder's radius plus the clearance and the smooth step moved out by 3
    CLEARANCE_WIDTH, so that it is at 95 % of the inflated height at the inflated edge. Rows:
    per forearm (FOREARM_LINKS), its URDF cylinder's axis points at FOREARM_AXIS_FRACTIONS.

    Off the platform the landing's arms, raised forward, swept into its back edge: in four of
    ten graph runs a forearm struck it 0-30 ms before touchdown.
    """
    x = cs.SX.sym('x', lay.NX)
    edge = cs.SX.sym('edge')
    height = cs.SX.sym('height')
    clearance = cs.SX.sym('clearance')
    rows = []
    for points, radius in _forearm_axis_points(kinematics, x):
        reach = radius + clearance
        box_top = cs.if_else(height > 0.0, height + reach, 0.0)
        for j in range(points.shape[1]):
            rows.append(points[2, j] - _box_step(points[0, j], edge, box_top,
                                                 (reach, 3.0 * CLEARANCE_WIDTH)))
    return cs.Function('forearm_clearance', [x, edge, height, clearance], [cs.vertcat(*rows)],
                       ['x', 'edge', 'height', 'clearance'], ['g_ge_0'])


def _forearm_axis_points(kinematics, x):
    """[(3 x len(FOREARM_AXIS_FRACTIONS) world points on the axis, radius)] of each forearm's
    URDF cylinder (FOREARM_LINKS) at the knot x."""
    result = []
    for link in FOREARM_LINKS:
        centre, axis, radius, length = link_collision_cylinder(link)
        offsets = [centre + fraction * length * axis for fraction in FOREARM_AXIS_FRACTIONS]
        result.append((kinematics.frame_points_function(link, offsets)(x[lay.Q]), radius))
    return result


def forearm_height_function(kinematics):
    """h(x): per forearm (FOREARM_LINKS), the height of its URDF cylinder's surface under the
    axis points at FOREARM_AXIS_FRACTIONS (the point's z less the radius: at or below the
    cylinder's lowest point there, however it is tilted), for a floor under the take-off's
    arms. A back flip planned from a landing's stance swung a forearm 2 cm into the floor in
    its crouch, and the phase manager called the non-foot contact a fall.
    """
    x = cs.SX.sym('x', lay.NX)
    rows = [points[2, j] - radius for points, radius in _forearm_axis_points(kinematics, x)
            for j in range(points.shape[1])]
    return cs.Function('forearm_height', [x], [cs.vertcat(*rows)], ['x'], ['height'])


class KinoDynamicProblem:
    """The NLP of one motion shape (see module doc); build once, solve many times."""

    def __init__(self, kinematics, n_stance, n_flight, aakd, ipopt_options=None, expand=True,
                 jit=False, foot_approach=False, knee_separation=False, arm_clearance=False,
                 structured=True, flight_torque_cuts=False, kernels=None, functions=None,
                 forearm_floor=False, stance_torque_cuts=False):
        self.kin = kinematics
        self.n_stance = int(n_stance)
        self.n_flight = int(n_flight)
        self.aakd = bool(aakd)
        self.foot_approach = bool(foot_approach)
        self.knee_separation = bool(knee_separation)
        self.arm_clearance = bool(arm_clearance)
        self.forearm_floor = bool(forearm_floor)
        self.flight_torque_cuts = bool(flight_torque_cuts)
        self.stance_torque_cuts = bool(stance_torque_cuts)
        self.n_knots = self.n_stance + self.n_flight + 1
        self.mass = kinematics.mass
        self.force_scale = FORCE_SCALE_FRACTION * self.mass * lay.GRAVITY
        self._ipopt_options = dict(ipopt_options or {})
        self._expand = bool(expand)
        self._jit = bool(jit)
        self._structured = bool(structured)
        self._kernels = kernels     # kernels.KernelCache of the derivative blocks, or None
        # knot_terms.KnotFunctionCache of this robot model's per-knot Functions and their
        # derivative blocks, shared with the other problems built on it (None: this one's).
        self._knot_functions = functions if functions is not None else KnotFunctionCache()
        start = time.perf_counter()
        self._build()
        self.build_time_s = time.perf_counter() - start

    # ---- per-knot casadi.Function factories ---------------------------------------------

    def _unscale(self, x):
        """NLP knot (forces scaled) -> physical quantities used by the factories."""
        return x[lay.F] * self.force_scale

    def _dynamics_function(self):
        x = cs.SX.sym('x', lay.NX)
        f = self._unscale(x)
        q, qd = x[lay.Q], x[lay.QD]
        r, h = x[lay.R], x[lay.H]
        force_sum = cs.SX.zeros(3)
        moment = cs.SX.zeros(3)
        for i in range(NC):
            fi = f[3 * i:3 * i + 3]
            force_sum += fi
            moment += cs.cross(x[lay.C][3 * i:3 * i + 3] - r, fi)
        linear = x[lay.RDD] - force_sum / self.mass - cs.DM([0, 0, -lay.GRAVITY])
        angular = x[lay.HD] - moment
        cam = h - self.kin.cam_function()(q, qd)
        return cs.Function('centroidal_dynamics', [x], [cs.vertcat(linear, angular, cam)],
                           ['x'], ['residual'])

    def _kinematics_function(self):
        x = cs.SX.sym('x', lay.NX)
        q = x[lay.Q]
        com = x[lay.R] - self.kin.com_function()(q)
        contacts = x[lay.C] - self.kin.contact_function()(q)
        return cs.Function('kinematic_agreement', [x], [cs.vertcat(com, contacts)], ['x'],
                           ['residual'])

    @staticmethod
    def _continuity_function(ballistic=False):
        x = cs.SX.sym('x', lay.NX)
        prev = cs.SX.sym('x_prev', lay.NX)
        dt = cs.SX.sym('dt')
        com_step = 0.5 * dt * (prev[lay.RD] + x[lay.RD]) if ballistic else dt * x[lay.RD]
        res = cs.vertcat(x[lay.Q] - prev[lay.Q] - dt * x[lay.QD],
                         x[lay.R] - prev[lay.R] - com_step,
                         x[lay.RD] - prev[lay.RD] - dt * x[lay.RDD],
                         x[lay.H] - prev[lay.H] - dt * x[lay.HD])
        name = 'ballistic_continuity' if ballistic else 'backward_euler'
        return cs.Function(name, [x, prev, dt], [res], ['x', 'x_prev', 'dt'],
                           ['residual'])

    @staticmethod
    def _joint_acceleration_function():
        x = cs.SX.sym('x', lay.NX)
        prev = cs.SX.sym('x_prev', lay.NX)
        dt = cs.SX.sym('dt')
        joint_rates = lay.SLICES['joint_velocity']
        acc = (x[joint_rates] - prev[joint_rates]) / dt
        return cs.Function('joint_acceleration', [x, prev, dt], [acc], ['x', 'x_prev', 'dt'],
                           ['sdd'])

    @staticmethod
    def _friction_function():
        x = cs.SX.sym('x', lay.NX)
        mu = cs.SX.sym('mu')
        rows = []
        for i in range(NC):
            fx, fy, fz = x[lay.F][3 * i], x[lay.F][3 * i + 1], x[lay.F][3 * i + 2]
            rows += [fx - mu * fz, -fx - mu * fz, fy - mu * fz, -fy - mu * fz]
        return cs.Function('friction_pyramid', [x, mu], [cs.vertcat(*rows)], ['x', 'mu'],
                           ['g_le_0'])

    @staticmethod
    def _clearance_function():
        x = cs.SX.sym('x', lay.NX)
        edge = cs.SX.sym('edge')
        height = cs.SX.sym('height')
        rows = []
        for i in range(NC):
            cx, cz = x[lay.C][3 * i], x[lay.C][3 * i + 2]
            box_top = cs.if_else(height > 0.0, height + CLEARANCE_HEIGHT_MARGIN, 0.0)
            rows.append(cz - _box_step(cx, edge, box_top, (CLEARANCE_OFFSET,)))
        return cs.Function('ground_clearance', [x, edge, height], [cs.vertcat(*rows)],
                           ['x', 'edge', 'height'], ['g_ge_0'])

    def _foot_separation_function(self):
        # Lateral (base-frame y) distance of the left toe and heel from the right ones. The
        # legs collide in the sim: a flip's plan that splayed its hips (yaw 0.8, ab/ad 0.6 rad)
        # crossed the heels in the tuck, and the heel-on-heel touch read as a touchdown.
        x = cs.SX.sym('x', lay.NX)
        rot = self.kin.rotation()(x[lay.SLICES['base_orientation']])
        points = cs.reshape(x[lay.C], 3, NC)
        rows = []
        for left, right in ((LEFT_TOE, RIGHT_TOE), (LEFT_HEEL, RIGHT_HEEL)):
            rows.append(cs.mtimes(rot[:, 1].T, points[:, left] - points[:, right]))
        return cs.Function('foot_separation', [x], [cs.vertcat(*rows)], ['x'], ['dy'])

    def _knee_separation_function(self):
        # Lateral (base-frame y) distance of the left knee from the right one. A back flip's
        # forward tuck (hip pitch past -1.6 rad, ab/ad 0.6 rad) crossed the knees by 0.13 m:
        # past 90 deg of hip flexion the ab/ad that spreads hanging legs brings raised thighs
        # together, and the feet's separation (the other end of the shanks) did not see it.
        x = cs.SX.sym('x', lay.NX)
        knees = self.kin.base_frame_position_function(KNEE_FRAMES)(x[lay.Q])
        return cs.Function('knee_separation', [x], [knees[1, 0] - knees[1, 1]], ['x'], ['dy'])

    def _knee_height_function(self):
        # Knee joints' height at touchdown: a back flip off the platform planned its knees
        # 0.17 m over the ground (feet behind the CoM for the turn) and the shins struck it.
        x = cs.SX.sym('x', lay.NX)
        heights = self.kin.frame_height_function(KNEE_FRAMES)(x[lay.Q])
        return cs.Function('knee_height', [x], [heights], ['x'], ['z'])

    @staticmethod
    def _foot_approach_function():
        # Each contact point's velocity relative to the CoM over one knot interval (backward
        # difference). Unbounded, a flip's plan kicks the legs out of the tuck in its last
        # knot (feet 7-14 m/s down and 3-8 m/s along, relative to the body): the flight's
        # joint PD lags it, the robot touches down 20-50 ms late, and the feet land sweeping:
        # off the platform they slid 9-18 cm towards the CoM and the flip went over.
        x = cs.SX.sym('x', lay.NX)
        prev = cs.SX.sym('x_prev', lay.NX)
        dt = cs.SX.sym('dt')
        rows = [(x[lay.C][3 * i:3 * i + 3] - prev[lay.C][3 * i:3 * i + 3]) / dt - x[lay.RD]
                for i in range(NC)]
        return cs.Function('foot_approach_velocity', [x, prev, dt], [cs.vertcat(*rows)],
                           ['x', 'x_prev', 'dt'], ['v_rel'])

    @staticmethod
    def _symmetry_function():
        # Left minus right joint positions: zero for a sagittally symmetric motion (equal
        # values mirror the legs and arms about the base x-z plane; the velocities follow from
        # the continuity rows).
        x = cs.SX.sym('x', lay.NX)
        values = x[lay.SLICES['joint_position']]
        rows = [values[left] - values[right] for left, right in MIRRORED_JOINTS]
        return cs.Function('left_minus_right', [x], [cs.vertcat(*rows)], ['x'], ['d'])

    def _torque_function(self):
        x = cs.SX.sym('x', lay.NX)
        x_ref = cs.SX.sym('x_ref', lay.NX)
        slope = cs.SX.sym('slope', 10)
        tau = self.kin.approximate_torque_function()(x[lay.Q], x_ref[lay.Q], self._unscale(x))
        legs = list(leg_joint_order())
        qd_legs = cs.vertcat(*[x[lay.QD][6 + j] for j in legs])
        return cs.Function('aakd_torque', [x, x_ref, slope],
                           [cs.vertcat(tau, tau + slope * qd_legs)],
                           ['x', 'x_ref', 'slope'], ['tau_and_back_emf'])

    @staticmethod
    def flight_torque_function():
        """A flight knot's joint torques by a flight-torque cut (see FLIGHT_TORQUE_COLUMNS):
        offset + gain [q; qd; qd_prev], the cut's values NLP parameters."""
        return _torque_cut_function(
            'flight_torque', FLIGHT_TORQUE_COLUMNS,
            lambda x, prev: cs.vertcat(x[lay.Q], x[lay.QD], prev[lay.QD]))

    def stance_torque_function(self):
        """A stance knot's joint torques by a stance-torque cut (see STANCE_TORQUE_COLUMNS):
        offset + gain [q; qd; qd_prev; f], f in N, the cut's values NLP parameters."""
        return _torque_cut_function(
            'stance_torque', STANCE_TORQUE_COLUMNS,
            lambda x, prev: cs.vertcat(x[lay.Q], x[lay.QD], prev[lay.QD], self._unscale(x)))

    @staticmethod
    def _cost_function():
        x = cs.SX.sym('x', lay.NX)
        x_ref = cs.SX.sym('x_ref', lay.NX)
        weight = cs.SX.sym('w', lay.NX)
        err = x - x_ref
        return cs.Function('tracking_cost', [x, x_ref, weight], [cs.sum1(weight * err * err)],
                           ['x', 'x_ref', 'w'], ['cost'])

    @staticmethod
    def _smoothing_function():
        x = cs.SX.sym('x', lay.NX)
        prev = cs.SX.sym('x_prev', lay.NX)
        dt = cs.SX.sym('dt')
        weight = cs.SX.sym('w')
        acc = (x[lay.QD] - prev[lay.QD]) / dt
        return cs.Function('acceleration_smoothing', [x, prev, dt, weight],
                           [weight * cs.sumsqr(acc)], ['x', 'x_prev', 'dt', 'w'], ['cost'])

    def _capture_point_function(self):
        # Touchdown: the capture point over the centre of the feet, so the landing can stop the
        # CoM over them. The ground's impulse acts at the feet, so what carries through the
        # impact is the whole body's angular momentum about them, L_c = h_G + (r - c) x m rd
        # (humanoid_description.centroidal.momentum_about_feet): the CoM's horizontal speed,
        # the spin (a flip lands turning at 9 kg m^2/s) and the moment of the vertical fall
        # onto feet that are not under the CoM (a 3.3 m/s fall onto feet 0.16 m ahead: 11 kg
        # m^2/s). After the impact the landing is a linear inverted pendulum of height h about
        # the feet moving at v = (L_c,y, -L_c,x) / (m h), whose capture point is
        # r + v sqrt(h / g) (scaled by capture_time_scale s).
        x = cs.SX.sym('x', lay.NX)
        capture_time = cs.SX.sym('capture_time')
        landing_height = cs.SX.sym('landing_height')
        target = cs.SX.sym('target', 2)   # the capture point's place from the feet's centre
        feet = sum(x[lay.C][3 * i:3 * i + 3] for i in range(NC)) / NC
        about_feet = x[lay.H] + self.mass * cs.cross(x[lay.R] - feet, x[lay.RD])
        speed = (about_feet[1], -about_feet[0])
        offset = cs.vertcat(*[
            feet[a] + target[a] - x[lay.R][a]
            - capture_time * speed[a] / (self.mass * landing_height) for a in (0, 1)])
        return cs.Function('capture_point_over_feet', [x, capture_time, landing_height, target],
                           [offset], ['x', 'capture_time', 'landing_height', 'target'],
                           ['offset'])

    @staticmethod
    def _landing_spot_function():
        x = cs.SX.sym('x', lay.NX)
        spot = cs.vertcat(*[sum(x[lay.C][3 * i + a] for i in range(NC)) / NC for a in (0, 1)])
        return cs.Function('landing_spot', [x], [spot], ['x'], ['xy'])

    # ---- NLP ---------------------------------------------------------------------------

    def _build(self):
        n = self.n_knots
        m = n - 1  # decision knots 1..N
        builders = {
            'dynamics': lambda: self._dynamics_function().expand(),
            'kinematics': lambda: self._kinematics_function().expand(),
            'continuity': self._continuity_function,
            'ballistic_continuity': lambda: self._continuity_function(ballistic=True),
            'friction': self._friction_function,
            'joint_acceleration': self._joint_acceleration_function,
            'clearance': self._clearance_function,
            'foot_separation': self._foot_separation_function,
            'symmetry': self._symmetry_function,
            'knee_height': self._knee_height_function,
            'capture_point': self._capture_point_function,
            'landing_spot': self._landing_spot_function,
            'cost': self._cost_function,
            'smoothing': self._smoothing_function,
        }
        if self.aakd:
            builders['torque'] = lambda: self._torque_function().expand()
        if self.foot_approach:
            builders['foot_approach'] = self._foot_approach_function
        if self.knee_separation:
            builders['knee_separation'] = self._knee_separation_function
        if self.arm_clearance:
            builders['arm_clearance'] = lambda: forearm_clearance_function(self.kin).expand()
        if self.forearm_floor:
            builders['forearm_height'] = lambda: forearm_height_function(self.kin).expand()
        if self.flight_torque_cuts:
            builders['flight_torque'] = self.flight_torque_function
        if self.stance_torque_cuts:
            builders['stance_torque'] = self.stance_torque_function
        self.functions = {name: self._knot_functions.function(name, build)
                          for name, build in builders.items()}
        fn = self.functions
        v = cs.MX.sym('V', lay.NX * m)
        p_x0 = cs.MX.sym('x0', lay.NX)
        p_ref = cs.MX.sym('x_ref', lay.NX, n)
        p_w = cs.MX.sym('w', lay.NX, n)
        # dt, mu, box edge, box height, w_smooth, capture time s sqrt(h / g) of the landing,
        # the landing's CoM height h over its surface, the forearms' clearance from the box,
        # the touchdown capture point's place from the feet (x, y)
        p_scalars = cs.MX.sym('scalars', 10)
        p_slope = cs.MX.sym('slope', 10)
        dt, mu, edge, height, w_smooth, capture_time, landing_height, arm_clearance = (
            p_scalars[i] for i in range(8))
        capture_target = p_scalars[8:10]
        x = cs.reshape(v, lay.NX, m)
        prev = cs.horzcat(p_x0, x[:, :-1])
        ns, nf = self.n_stance, self.n_flight
        terms = [
            KnotTerm('dynamics', fn['dynamics'], 0, m, False),
            KnotTerm('kinematics', fn['kinematics'], 0, m, False),
            KnotTerm('continuity', fn['continuity'], 0, ns, True, (dt,)),
            KnotTerm('continuity', fn['ballistic_continuity'], ns, m - ns, True, (dt,)),
            KnotTerm('friction', fn['friction'], 0, ns, False, (mu,)),
            KnotTerm('joint_acceleration', fn['joint_acceleration'], 0, m, True, (dt,)),
        ]
        if self.forearm_floor:
            terms.append(KnotTerm('forearm_height', fn['forearm_height'], 0, ns, False))
        if nf > 1:
            terms.append(KnotTerm('clearance', fn['clearance'], ns, nf - 1, False,
                                  (edge, height)))
        if self.arm_clearance and nf > 1:
            # The flight's knots before the touchdown: the touchdown's arms are bounded
            # (max_touchdown_shoulder_abad, min_touchdown_shoulder_pitch), 17 cm clear in the
            # platform back flip's plan. With the touchdown knot in, IPOPT found another
            # optimum, its feet 3.6 cm nearer the platform, which lands 17/37 closed loop.
            terms.append(KnotTerm('arm_clearance', fn['arm_clearance'], ns, nf - 1, False,
                                  (edge, height, arm_clearance)))
        terms.append(KnotTerm('foot_separation', fn['foot_separation'], ns, m - ns, False))
        if self.knee_separation:
            terms.append(KnotTerm('knee_separation', fn['knee_separation'], ns, m - ns, False))
        terms.append(KnotTerm('symmetry', fn['symmetry'], 0, m, False))
        terms.append(KnotTerm('knee_height', fn['knee_height'], m - 1, 1, False))
        if self.foot_approach:
            last = min(FOOT_APPROACH_KNOTS, nf)
            terms.append(KnotTerm('foot_approach', fn['foot_approach'], m - last, last, True,
                                  (dt,)))
        if self.aakd:
            terms.append(KnotTerm('torque', fn['torque'], 0, ns, False,
                                  (p_ref[:, 1:ns + 1], p_slope)))
        terms.append(KnotTerm('capture_point_over_feet', fn['capture_point'],
                              m - 1, 1, False, (capture_time, landing_height, capture_target)))
        # Where the robot comes to rest: the mean contact point at touchdown (a box, planner).
        terms.append(KnotTerm('landing_spot', fn['landing_spot'], m - 1, 1, False))
        p_cut = cs.MX.sym('flight_torque_cut', FLIGHT_TORQUE_CUT_SIZE, nf)
        if self.flight_torque_cuts:
            # Last, so a solution of the problem without it warm starts this one (its g is a
            # prefix of this g).
            terms.append(KnotTerm('flight_torque', fn['flight_torque'], ns, nf, True, (p_cut,)))
        p_stance_cut = cs.MX.sym('stance_torque_cut', STANCE_TORQUE_CUT_SIZE, ns)
        if self.stance_torque_cuts:
            # After the flight's, for the same reason.
            terms.append(KnotTerm('stance_torque', fn['stance_torque'], 0, ns, True,
                                  (p_stance_cut,)))
        costs = [KnotTerm('tracking', fn['cost'], 0, m, False, (p_ref[:, 1:], p_w[:, 1:])),
                 KnotTerm('smoothing', fn['smoothing'], 0, m, True, (dt, w_smooth))]
        groups = []
        # (name, first row in g, rows per knot, first decision knot, knots) of each term, in
        # g's order (a group's terms are consecutive): a row's knot, for a failed solve's report.
        self.term_rows = []
        row = 0
        for term in terms:
            expr = term.evaluate(x, prev)
            self.term_rows.append((term.name, row, expr.size1(), term.first, term.count))
            row += expr.numel()
            if groups and groups[-1][0] == term.name:
                groups[-1] = (term.name, cs.vertcat(cs.vec(groups[-1][1]), cs.vec(expr)))
            else:
                groups.append((term.name, expr))
        tracking, smoothing = (cs.sum2(term.evaluate(x, prev)) for term in costs)
        self.groups = []
        offset = 0
        for name, expr in groups:
            size = expr.numel()
            self.groups.append((name, offset, size))
            offset += size
        g = cs.vertcat(*[cs.vec(expr) for _, expr in groups])
        tracking = cs.sum2(fn['cost'].map(m)(x, p_ref[:, 1:], p_w[:, 1:]))
        smoothing = cs.sum2(fn['smoothing'].map(m)(x, prev, dt, w_smooth))
        params = cs.vertcat(p_x0, cs.vec(p_ref), cs.vec(p_w), p_scalars, p_slope)
        if self.flight_torque_cuts:
            params = cs.vertcat(params, cs.vec(p_cut))
        if self.stance_torque_cuts:
            params = cs.vertcat(params, cs.vec(p_stance_cut))
        self._n_params = params.numel()
        nlp = {'x': v, 'p': params, 'f': tracking + smoothing, 'g': g}
        options = {
            'ipopt.print_level': 0, 'print_time': False, 'ipopt.sb': 'yes',
            'ipopt.linear_solver': 'mumps', 'ipopt.mu_strategy': 'adaptive',
            'ipopt.tol': 1e-6, 'ipopt.constr_viol_tol': 1e-6, 'ipopt.max_iter': 1000,
            'ipopt.nlp_scaling_method': 'gradient-based',
            'ipopt.bound_relax_factor': 0.0,
            # No 'nlp_grad' (the Lagrangian's gradient in x and p, for lam_p, which nothing
            # reads): casadi builds it by reverse AD over the whole expanded NLP, 3.5-4.5 s of
            # a 5 s nlpsol set-up; IPOPT's own multipliers (lam_x, lam_g) are unaffected.
            'no_nlp_grad': True, 'calc_lam_p': False,
        }
        options.update({f'ipopt.{k}': val for k, val in self._ipopt_options.items()})
        options['expand'] = self._expand
        if self._structured and self._expand:
            # f and g expanded here, not by nlpsol: its 'expand' would expand the custom
            # derivative Functions too (20 s of a 23 s build). f, g and grad f stay one SX
            # graph, evaluated as before the structured derivatives were added.
            expanded = cs.Function('nlp', [v, params], [nlp['f'], nlp['g']]).expand()
            v_sx, p_sx = cs.SX.sym('V', v.numel()), cs.SX.sym('p', params.numel())
            f_sx, g_sx = expanded(v_sx, p_sx)
            nlp = {'x': v_sx, 'p': p_sx, 'f': f_sx, 'g': g_sx}
            options['expand'] = False
        if self._jit:
            options.update({'jit': True, 'compiler': 'shell',
                            'jit_options': {'flags': ['-O1'], 'verbose': False}})
        self.deadline = DeadlineCallback(v.numel(), g.numel(), self._n_params)
        options['iteration_callback'] = self.deadline
        if self._structured:
            options['jac_g'], options['hess_lag'] = structured_derivatives(
                terms, costs, v, params, x, prev, self._kernels, self._knot_functions)
        self.solver = cs.nlpsol('kinodynamic', 'ipopt', nlp, options)
        self._nlp, self._options, self._warm_solver = nlp, options, None
        self._cost_terms_fn = cs.Function('cost_parts', [v, params], [tracking, smoothing])
        self._residual_fn = cs.Function('residuals', [v, params], [g])

    @property
    def warm_solver(self):
        """IPOPT started from a converged neighbour's primal and dual values (built on first
        use; with structured derivatives it shares their Functions, so only f and g expand)."""
        self.build_warm_solver()
        return self._warm_solver

    def build_warm_solver(self):
        """Build warm_solver now if it is not yet; returns the seconds it took (0 if built)."""
        if self._warm_solver is not None:
            return 0.0
        start = time.perf_counter()
        options = dict(self._options)
        options.update({f'ipopt.{k}': v for k, v in WARM_START_OPTIONS.items()})
        self._warm_solver = cs.nlpsol('kinodynamic_warm', 'ipopt', self._nlp, options)
        return time.perf_counter() - start

    # ---- per-request data ----------------------------------------------------------------

    def worst_row(self, violation):
        """(group name, its violation, decision knot) of the largest entry of violation (a
        value per row of g)."""
        row = int(np.argmax(violation))
        name, first, per_knot, knot, _ = next(t for t in reversed(self.term_rows)
                                              if t[1] <= row and t[2] > 0)
        return name, float(violation[row]), knot + (row - first) // per_knot

    def _scale_knots(self, knots):
        out = np.array(knots, dtype=float)
        out[:, lay.F] /= self.force_scale
        return out

    def pack_parameters(self, task, x0, ref, weights, mu, slope, w_smooth, flight_torque_cut=None,
                        stance_torque_cut=None):
        """The NLP parameter vector of a request (x0, ref with forces in N); flight_torque_cut:
        (FLIGHT_TORQUE_CUT_SIZE, n_flight) of a problem built with flight-torque cuts,
        stance_torque_cut: (STANCE_TORQUE_CUT_SIZE, n_stance) of one built with stance-torque
        cuts (zeros: none; a knot's rows are only held by their bounds)."""
        refs = self._scale_knots(ref)
        w = np.array(weights, dtype=float)
        w[:, lay.F] *= self.force_scale ** 2
        height = max(ref[-1, lay.R][2] - task.landing_surface, 0.0)
        capture_time = task.capture_time_scale * np.sqrt(height / lay.GRAVITY)
        scalars = [task.dt, mu, task.box_edge, task.box_height, w_smooth, capture_time,
                   max(height, 0.1), task.arm_edge_clearance or 0.0, *task.capture_point_target]
        parts = [self._scale_knots(x0[None, :])[0], refs.T.ravel(order='F'),
                 w.T.ravel(order='F'), scalars, slope]
        if self.flight_torque_cuts:
            parts.append(_cut_parameters('flight_torque_cut', flight_torque_cut,
                                         (FLIGHT_TORQUE_CUT_SIZE, self.n_flight)))
        if self.stance_torque_cuts:
            parts.append(_cut_parameters('stance_torque_cut', stance_torque_cut,
                                         (STANCE_TORQUE_CUT_SIZE, self.n_stance)))
        return np.concatenate(parts)


def _torque_cut_function(name, n_columns, columns_of):
    """The Function (x, x_prev, cut) -> tau of a torque cut: cut = [offset (NJ); gain (NJ x
    n_columns) column-major], tau = offset + gain columns_of(x, x_prev)."""
    x = cs.SX.sym('x', lay.NX)
    prev = cs.SX.sym('x_prev', lay.NX)
    cut = cs.SX.sym('cut', NJ * (1 + n_columns))
    gain = cs.reshape(cut[NJ:], NJ, n_columns)
    return cs.Function(name, [x, prev, cut], [cut[:NJ] + cs.mtimes(gain, columns_of(x, prev))],
                       ['x', 'x_prev', 'cut'], ['tau'])


def _cut_parameters(name, cut, shape):
    """A cut's NLP parameters (column-major) from its (rows, knots) values; zeros for None."""
    cut = np.zeros(shape) if cut is None else np.asarray(cut, dtype=float)
    if cut.shape != shape:
        raise ValueError(f'{name} has shape {cut.shape}, expected {shape}')
    return cut.ravel(order='F')
