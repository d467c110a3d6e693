"""The plan object the planner returns (plain dataclasses and numpy arrays, no ROS)."""

from dataclasses import dataclass, field

import numpy as np


@dataclass
class PlanStats:
    """How a plan was obtained and checked."""

    success: bool
    solver_status: str                 # IPOPT's return status
    solve_time_s: float                # wall time of the IPOPT call
    iterations: int = 0
    solve_cpu_time_s: float = float('nan')  # CPU time of this process during the IPOPT call
    warm_started_from: dict = None     # the neighbouring request's parameters, None if cold
    build_time_s: float = 0.0          # NLP construction (0 when the problem was cached)
    torque_cut_rounds: int = 0         # re-solves with torque cuts (Planner._cut_torques)
    max_torque_ratio: float = float('nan')   # worst |tau| / limit, eq. (13) exact check
    max_torque_ratio_per_joint: np.ndarray = field(default_factory=lambda: np.zeros(0))
    max_dynamics_residual: float = float('nan')   # worst eq. (9) / continuity gap
    residuals: dict = field(default_factory=dict)   # worst gap per constraint group
    largest_gap: tuple = ('', 0.0, 0)  # (constraint group, gap, knot) of the worst row
    terminal_error: dict = field(default_factory=dict)
    cost_terms: dict = field(default_factory=dict)  # value of each named weighted cost term
    planned_bus_voltage: float = float('nan')  # V the AAKD torque-speed lines assume
    min_check_bus_voltage: float = float('nan')  # lowest bus (battery model) of the check
    max_base_wrench_residual: float = float('nan')  # unactuated rows of eq. (13)
    from_cache: bool = False


@dataclass
class MotionPlan:
    """A planned motion: take-off trajectory through flight to touchdown, and what to hold.

    Arrays have one row per knot (n knots, t = k dt, knot 0 the standing start): stance knots to
    lift-off, then the flight knots to touchdown. World frame (x forward, y left, z up); forces
    in N exerted by the ground on the robot; contact order left_toe, left_heel, right_toe,
    right_heel; joints in JOINT_NAMES order.
    """

    motion: str
    mode: str                          # 'aakd' or 'kd'
    parameters: dict                   # the motion parameters it was planned with
    scene: str
    scene_height: float
    dt: float
    orientation_sequence: str          # 'yxz' or 'zyx': R = R_a1 R_a2 R_a3 (kinematics.py)
    time: np.ndarray                   # (n,)
    base_position: np.ndarray          # (n, 3) base origin
    base_orientation: np.ndarray       # (n, 4) quaternion x, y, z, w
    base_angles: np.ndarray            # (n, 3) the planner's angles (main angle first)
    base_linear_velocity: np.ndarray   # (n, 3) world, of the base origin
    base_angular_velocity: np.ndarray  # (n, 3) world
    joint_position: np.ndarray         # (n, 16)
    joint_velocity: np.ndarray         # (n, 16)
    com_position: np.ndarray           # (n, 3)
    com_velocity: np.ndarray           # (n, 3)
    com_acceleration: np.ndarray       # (n, 3)
    cam: np.ndarray                    # (n, 3) centroidal angular momentum, kg m^2/s
    cam_rate: np.ndarray               # (n, 3)
    contact_position: np.ndarray       # (n, 4, 3)
    contact_force: np.ndarray          # (n, 4, 3)
    in_contact: np.ndarray             # (n, 4) bool, the fixed schedule
    liftoff_time: float                # s from the start
    touchdown_time: float              # s, predicted
    flight_joint_position: np.ndarray  # (16,) posture held by joint PD in flight (mid-flight)
    landing_joint_position: np.ndarray  # (16,) posture at touchdown
    # (4,) quaternion xyzw the landing ends in: the touchdown's, turned on by the motion's
    # landing turn about its main axis (the touchdown's when it has none)
    landing_base_orientation: np.ndarray
    landing_com_position: np.ndarray   # (3,) CoM at touchdown
    target_rotation: float             # rad about target_axis
    target_axis: np.ndarray            # (3,) unit axis of the main rotation
    exact_joint_torque: np.ndarray     # (n, 16) eq. (13) with Pinocchio, N m
    stats: PlanStats
    # the WBIC's flight corrections of the motion (motions.FLIGHT_CORRECTIONS names)
    flight_corrections: tuple = ()
    measured_start: bool = False   # knot 0 is a measured stance, not the stand pose
    # (n, 16) exact_joint_torque against the full actuator model at each knot (1.0 = on it);
    # the planner's exact check fills it (None in a plan rebuilt from a message)
    exact_torque_ratio: np.ndarray = None
    # (n, layout.NX) the optimisation's knots X_k (forces in N): what the torque cuts
    # linearise (None in a plan rebuilt from a message)
    knots: np.ndarray = None

    @property
    def n_knots(self):
        return len(self.time)

    @property
    def liftoff_index(self):
        """Index of the last stance knot."""
        return int(np.flatnonzero(self.in_contact.any(axis=1))[-1])
