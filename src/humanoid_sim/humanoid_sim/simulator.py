"""MuJoCo simulation of the MIT Humanoid with its actuator and battery model (no ROS inside).

Every physics step does what the motor drivers and the battery do on the robot:
  1. the joint command (PD + feed-forward) is evaluated at physics rate,
  2. the torque is clipped to the interval the actuator model allows at the present joint
     speed and bus voltage (eq. (1)-(3)),
  3. MuJoCo integrates one step,
  4. the battery model turns the power drawn (eq. (4)) into the bus voltage of the next step
     (eq. (5)). The one-step lag (1 ms) is far below the pack's electrical time constants that
     matter here and keeps the step explicit.
Joint armature (reflected rotor inertia), viscous damping and Coulomb friction come from the
actuator configuration and are MuJoCo joint properties (implicit, stable at 1 kHz).
"""
from dataclasses import dataclass

import mujoco
import numpy as np

from humanoid_actuators.plugin import ActuatorPlugin
from humanoid_description.joints import CONTACT_NAMES, FOOT_LINKS, JOINT_NAMES, NUM_JOINTS
from humanoid_description.model import (build_mujoco_spec, load_pinocchio_model,
                                        start_surface_height)
from humanoid_description.parameters import yaml_parameters
from humanoid_description.poses import base_height_on_surface, pose_joint_positions

# config/sim.yaml, the one source of the simulator's defaults (the sim node's parameters).
_FILE = yaml_parameters('sim.yaml', 'sim_node')

# A touch sensor reading above this force (N) counts as contact: well above the sensor noise of
# resting contact jitter, well below a foot's share of the weight (21 kg * 9.81 / 4 = 52 N).
CONTACT_FORCE_THRESHOLD = 5.0
# m/s: the largest speed change a push may give the pushed body, free-floating (before any
# contact acts). The motions' fastest moment is the platform back flip's 3.3 m/s fall onto its
# feet; 5 m/s (a fall from 1.3 m) is a hard shove, not a launch.
MAX_PUSH_SPEED_CHANGE = 5.0
# m: the lowest contact point of a reset may start this far below the start surface (MuJoCo's
# soft contacts sink ~1 mm under the weight) ...
MAX_START_PENETRATION = 0.005
# ... and this far above it: a 1 m drop lands at 4.4 m/s, under MAX_PUSH_SPEED_CHANGE.
MAX_START_DROP = 1.0
# m: |x|, |y| of a reset's base; the scenes' boxes are within 1 m of the origin.
MAX_START_XY = 10.0


@dataclass
class JointCommandArrays:
    """A joint command as arrays in joint order; damping=True ignores all but kd_damping."""

    q_des: np.ndarray
    qd_des: np.ndarray
    tau_ff: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    damping: bool = False


def damping_command(kd):
    """A command that only damps the joints (safe mode)."""
    zeros = np.zeros(NUM_JOINTS)
    return JointCommandArrays(zeros, zeros, zeros, zeros, np.full(NUM_JOINTS, float(kd)), True)


_COMMAND_FIELDS = ('q_des', 'qd_des', 'tau_ff', 'kp', 'kd')


def validate_command(command):
    """Raise ValueError if a command has wrong lengths, non-finite values or negative gains."""
    values = [np.asarray(getattr(command, field), dtype=float) for field in _COMMAND_FIELDS]
    # One test of the whole command; the field at fault is looked for only on failure.
    if (all(value.shape == (NUM_JOINTS,) for value in values)
            and np.isfinite(np.concatenate(values)).all()
            and (np.concatenate(values[3:]) >= 0.0).all()):
        return
    for field in _COMMAND_FIELDS:
        value = np.asarray(getattr(command, field), dtype=float)
        if value.shape != (NUM_JOINTS,):
            raise ValueError(f'{field} has {value.size} entries, expected {NUM_JOINTS}')
        if not np.isfinite(value).all():
            raise ValueError(f'{field} holds NaN or inf')
        if field in ('kp', 'kd') and (value < 0.0).any():
            raise ValueError(f'{field} is negative for joint '
                             f'{JOINT_NAMES[int(np.argmax(value < 0.0))]}')


@dataclass
class Perturbation:
    """Sim-only model changes for robustness trials (controllers are not told)."""

    # each link's mass scaled by U(1 - s, 1 + s)
    link_mass_scale: float = _FILE['perturb_mass_scale']
    ground_friction_range: tuple = (_FILE['perturb_friction_min'],
                                    _FILE['perturb_friction_max'])
    # rad, std of the noise on published joint angles
    joint_position_noise: float = _FILE['perturb_joint_noise']
    contact_jitter_s: float = _FILE['perturb_contact_jitter_s']  # s, most delay of the flags


class HumanoidSimulator:
    """The robot in a scene, stepped with the actuator/battery plugin.

    Named accessors over MuJoCo's raw arrays; a seeded numpy Generator is passed in for the
    perturbations and sensor noise; the model is validated when built.
    """

    def __init__(self, actuator_model, battery, scene=_FILE['scene'], scene_height=None,
                 physics_rate_hz=_FILE['physics_rate_hz'],
                 control_rate_hz=_FILE['control_rate_hz'],
                 ground_friction=_FILE['ground_friction'],
                 actuator_plugin=_FILE['actuator_plugin'], rng=None, perturbation=None):
        if physics_rate_hz < 1000.0:
            raise ValueError(f'physics rate {physics_rate_hz} Hz is below 1 kHz')
        steps = physics_rate_hz / control_rate_hz
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ValueError('physics rate must be an integer multiple of the control rate')
        self.actuators = actuator_model
        self.battery = battery
        self.actuator_plugin = bool(actuator_plugin)
        # PD law + clip + battery in one compiled call per physics step (numpy if not built).
        self._plugin = ActuatorPlugin(actuator_model, battery)
        self.physics_dt = 1.0 / physics_rate_hz
        self.steps_per_tick = int(round(steps))
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.perturbation = perturbation
        self.ground_friction = float(ground_friction)
        self._pin_model = load_pinocchio_model()
        self.build(scene, scene_height)

    # ----------------------------------------------------------------- model and reset
    def build(self, scene, scene_height=None):
        """(Re)build the MuJoCo model of a scene and reset to the stand pose."""
        friction = self.ground_friction
        if self.perturbation is not None:
            low, high = self.perturbation.ground_friction_range
            friction = float(self.rng.uniform(low, high))
        params = {'armature': self.actuators.reflected_inertia,
                  'damping': self.actuators.damping, 'friction': self.actuators.friction}
        spec = build_mujoco_spec(scene, scene_height, params, friction, self.physics_dt)
        self.model = spec.compile()
        if self.perturbation is not None and self.perturbation.link_mass_scale > 0.0:
            s = self.perturbation.link_mass_scale
            scale = self.rng.uniform(1.0 - s, 1.0 + s, size=self.model.nbody)
            scale[0] = 1.0
            self.model.body_mass[:] *= scale
            self.model.body_inertia[:] *= scale[:, None]
        self.data = mujoco.MjData(self.model)
        self.scene = scene
        self.scene_height = scene_height
        self.applied_ground_friction = friction
        self._validate_model()
        self._joint_qpos = np.array([self.model.jnt_qposadr[self.model.joint(n).id]
                                     for n in JOINT_NAMES])
        self._joint_dof = np.array([self.model.jnt_dofadr[self.model.joint(n).id]
                                    for n in JOINT_NAMES])
        self._touch_adr = np.array([self.model.sensor_adr[self.model.sensor(f'{c}_touch').id]
                                    for c in CONTACT_NAMES])
        self._foot_bodies = {self.model.body(name).id for name in FOOT_LINKS}
        self._leg_side = self._body_leg_sides()
        self._base_body = self.model.body('base').id
        # Per body, for non_foot_contacts' array test: its leg (0 none, 1 left, 2 right),
        # whether it is a foot, and its name.
        self._body_leg = np.zeros(self.model.nbody, dtype=int)
        for body, side in self._leg_side.items():
            self._body_leg[body] = 1 if side == 'left' else 2
        self._body_is_foot = np.zeros(self.model.nbody, dtype=bool)
        self._body_is_foot[list(self._foot_bodies)] = True
        self._body_names = [self.model.body(body).name for body in range(self.model.nbody)]
        # The bodies a contact can be reported for: neither the world nor a foot.
        self._body_reported = ~self._body_is_foot
        self._body_reported[0] = False
        self._joint_lower = self.model.jnt_range[[self.model.joint(n).id for n in JOINT_NAMES], 0]
        self._joint_upper = self.model.jnt_range[[self.model.joint(n).id for n in JOINT_NAMES], 1]
        self.reset()

    def _validate_model(self):
        if self.model.nu != NUM_JOINTS:
            raise ValueError(f'model has {self.model.nu} actuators, expected {NUM_JOINTS}')
        names = [self.model.actuator(i).name for i in range(self.model.nu)]
        if tuple(names) != JOINT_NAMES:
            raise ValueError(f'actuator order {names} differs from JOINT_NAMES')
        if self.model.nsensor != len(CONTACT_NAMES):
            raise ValueError('expected one touch sensor per contact point')

    def _body_leg_sides(self):
        sides = {}
        for body in range(self.model.nbody):
            name = self.model.body(body).name
            for side in ('left', 'right'):
                if name.startswith(side) and any(p in name for p in ('leg', 'foot', 'toe',
                                                                      'heel')):
                    sides[body] = side
        return sides

    def start_position(self, pose='stand', base_position=None, scene=None, scene_height=None):
        """The base position of a reset to a pose (on the start surface of the scene, this one's
        by default), checked: ValueError with the limit if it is not 3 finite numbers, is
        beyond MAX_START_XY, or puts the lowest contact point more than MAX_START_PENETRATION
        under the start surface or more than MAX_START_DROP above it. Changes nothing."""
        # (The height before the scene: a scene given without a height is at its default.)
        scene_height = self.scene_height if scene is None else scene_height
        scene = self.scene if scene is None else scene
        q_joints = pose_joint_positions(pose)
        surface = start_surface_height(scene, scene_height)
        height = base_height_on_surface(self._pin_model, q_joints, surface)
        if base_position is None:
            return np.array([0.0, 0.0, height + 0.002])
        position = np.asarray(base_position, dtype=float)
        if position.shape != (3,) or not np.isfinite(position).all():
            raise ValueError(f'base_position must be 3 finite numbers (x, y, z), not '
                             f'{np.asarray(base_position).tolist()}')
        if np.any(np.abs(position[:2]) > MAX_START_XY):
            raise ValueError(f'base_position x, y {position[:2].tolist()} m: at most '
                             f'{MAX_START_XY} m from the origin')
        lowest = position[2] - height + surface     # the lowest contact point's z
        if lowest < surface - MAX_START_PENETRATION:
            raise ValueError(f'base_position z {position[2]:.3f} m puts the feet '
                             f'{surface - lowest:.3f} m under the start surface (z '
                             f'{surface:.3f} m): the base must be at least at z '
                             f'{height - MAX_START_PENETRATION:.3f} m in pose {pose!r}')
        if lowest > surface + MAX_START_DROP:
            raise ValueError(f'base_position z {position[2]:.3f} m puts the feet '
                             f'{lowest - surface:.3f} m above the start surface: at most '
                             f'{MAX_START_DROP} m (base z <= {height + MAX_START_DROP:.3f} m)')
        return position

    def reset(self, pose='stand', base_position=None):
        """Reset time, state, battery and command to a named pose on the start surface
        (ValueError, with nothing changed, for a bad pose or base position)."""
        q_joints = pose_joint_positions(pose)
        position = self.start_position(pose, base_position)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[0:3] = position
        self.data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
        self.data.qpos[self._joint_qpos] = q_joints
        mujoco.mj_forward(self.model, self.data)
        self.bus_voltage = self.battery.full_voltage
        self.battery_power = 0.0
        self.bus_floor_active = False
        self.tau_requested = np.zeros(NUM_JOINTS)
        self.tau_applied = np.zeros(NUM_JOINTS)
        self.clip_velocity = np.zeros(NUM_JOINTS)
        self.clip_bus_voltage = self.bus_voltage
        self.saturated = np.zeros(NUM_JOINTS, dtype=bool)
        self.saturated_steps = np.zeros(NUM_JOINTS, dtype=np.int64)
        self.physics_steps = 0
        self.steps_any_saturated = 0
        self.tick = 0
        self.command = JointCommandArrays(q_joints.copy(), np.zeros(NUM_JOINTS),
                                          np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS),
                                          np.zeros(NUM_JOINTS))
        self._push_force = np.zeros(3)
        self._push_body = 0
        self._push_steps_left = 0
        self._contact_history = []
        self._reading = None           # (tick, joint angles, contact flags) as the sensors read

    # ----------------------------------------------------------------- accessors
    @property
    def time(self):
        return float(self.data.time)

    @property
    def base_position(self):
        return self.data.qpos[0:3].copy()

    @property
    def base_quaternion_wxyz(self):
        return self.data.qpos[3:7].copy()

    @property
    def base_rotation(self):
        return self.data.xmat[self._base_body].reshape(3, 3).copy()

    @property
    def base_linear_velocity_world(self):
        # MuJoCo's free joint: linear velocity in the world frame, angular in the body frame.
        return self.data.qvel[0:3].copy()

    @property
    def base_angular_velocity_world(self):
        return self.base_rotation @ self.data.qvel[3:6]

    @property
    def joint_positions(self):
        return self.data.qpos[self._joint_qpos].copy()

    @property
    def joint_velocities(self):
        return self.data.qvel[self._joint_dof].copy()

    @property
    def joint_lower_limits(self):
        return self._joint_lower.copy()

    @property
    def joint_upper_limits(self):
        return self._joint_upper.copy()

    @property
    def foot_normal_forces(self):
        return self.data.sensordata[self._touch_adr].copy()

    @property
    def foot_contacts(self):
        return self.foot_normal_forces > CONTACT_FORCE_THRESHOLD

    @property
    def com_position(self):
        return self.data.subtree_com[self._base_body].copy()

    def non_foot_contacts(self):
        """Names of robot bodies other than the feet touching the world or the other leg."""
        # (Collision filtering already keeps the torso and arms off the legs.)
        if self.data.ncon == 0:
            return []
        # On the arrays of all contacts at once (a Python loop over data.contact[i] cost
        # 0.1 ms a tick standing on 16 contact points).
        pairs = self.model.geom_bodyid[self.data.contact.geom]      # (ncon, 2) bodies
        if not self._body_reported[pairs].any():
            return []      # feet on the world or on each other only (standing, landing)
        b1, b2 = pairs[:, 0], pairs[:, 1]
        leg1, leg2 = self._body_leg[b1], self._body_leg[b2]
        leg_to_leg = (leg1 != 0) & (leg2 != 0) & (leg1 != leg2)
        # Else only a contact with the world counts (the torso box touching its own hips,
        # say, is not a contact here).
        counted = leg_to_leg | (b1 == 0) | (b2 == 0)
        bodies = np.concatenate([b1[counted], b2[counted]])
        # A foot on the ground, or on the other foot, is a foot contact.
        bodies = bodies[self._body_reported[bodies]]
        return sorted({self._body_names[body] for body in bodies.tolist()})

    # ----------------------------------------------------------------- commands
    def set_command(self, command):
        """Validate and hold a command until the next one (ValueError if it is bad)."""
        if not command.damping:
            validate_command(command)
        self.command = command

    def push_speed_change(self, body_id, impulse):
        """(3,) m/s: the velocity change of a body's CoM from an impulse (N s, world) on it,
        the robot free-floating in its present configuration (J M^-1 J^T impulse)."""
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jacBodyCom(self.model, self.data, jacp, None, body_id)
        solved = np.zeros_like(jacp)
        mujoco.mj_solveM(self.model, self.data, solved, jacp)
        return (jacp @ solved.T) @ np.asarray(impulse, dtype=float)

    def check_push(self, body, impulse, duration):
        """The body id of a push, checked (ValueError with the limit; changes nothing)."""
        impulse = np.asarray(impulse, dtype=float)
        if impulse.shape != (3,) or not np.isfinite(impulse).all():
            raise ValueError('impulse must be 3 finite numbers')
        if not (np.isfinite(duration) and 0.0 < duration <= 1.0):
            raise ValueError(f'duration must be in (0, 1] s, not {duration}')
        body_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        if body_id < 1:
            raise ValueError(f'unknown body {body!r}')
        change = float(np.linalg.norm(self.push_speed_change(body_id, impulse)))
        if change > MAX_PUSH_SPEED_CHANGE:
            largest = np.linalg.norm(impulse) * MAX_PUSH_SPEED_CHANGE / change
            raise ValueError(f'an impulse of {np.linalg.norm(impulse):.3g} N s on {body} would '
                             f'change its speed by {change:.3g} m/s (free-floating), above the '
                             f'{MAX_PUSH_SPEED_CHANGE} m/s limit: at most {largest:.3g} N s '
                             'in this direction')
        return body_id

    def apply_push(self, body, impulse, duration):
        """TEST-ONLY DISTURBANCE: spread an impulse (N s, world) on a body over duration s."""
        body_id = self.check_push(body, impulse, duration)
        impulse = np.asarray(impulse, dtype=float)
        steps = max(1, int(round(duration / self.physics_dt)))
        self._push_body = body_id
        self._push_force = impulse / (steps * self.physics_dt)
        self._push_steps_left = steps

    # ----------------------------------------------------------------- stepping
    def _motor_torque(self, q, qd):
        c = self.command
        if c.damping:
            return -c.kd * qd
        return c.tau_ff + c.kp * (c.q_des - q) + c.kd * (c.qd_des - qd)

    def physics_step(self):
        """One physics step with the actuator/battery plugin.

        With the plugin, tau_requested, tau_applied and saturated are the plugin's buffers,
        overwritten by the next step (copy them to keep them).
        """
        q = self.data.qpos[self._joint_qpos]
        qd = self.data.qvel[self._joint_dof]
        # What the clip sees this step (published with the state, so that a bag can check the
        # applied torque against the interval it had to respect).
        self.clip_velocity = qd
        self.clip_bus_voltage = self.bus_voltage
        if self.actuator_plugin:
            # PD law, clip at the present bus voltage, eq. (4) power, eq. (5) next bus voltage.
            c = self.command
            (self.tau_requested, applied, saturated, self.battery_power, self.bus_voltage,
             self.bus_floor_active) = self._plugin.step(
                q, qd, c.q_des, c.qd_des, c.tau_ff, c.kp, c.kd, c.damping, self.bus_voltage,
                self.saturated_steps)
            self.saturated = saturated
            self.steps_any_saturated += bool(saturated.any())
        else:
            applied = self.tau_requested = self._motor_torque(q, qd)
        self.tau_applied = applied
        self.data.ctrl[:] = applied
        if self._push_steps_left > 0:
            self.data.xfrc_applied[self._push_body, 0:3] = self._push_force
            self._push_steps_left -= 1
        else:
            self.data.xfrc_applied[self._push_body, 0:3] = 0.0
        mujoco.mj_step(self.model, self.data)
        self.physics_steps += 1

    def step_tick(self):
        """Advance one control tick (steps_per_tick physics steps)."""
        for _ in range(self.steps_per_tick):
            self.physics_step()
        self.tick += 1

    def clear_step_counters(self):
        """Reset the per-publish saturation counters."""
        self.saturated_steps[:] = 0
        self.physics_steps = 0
        self.steps_any_saturated = 0

    def measured_joint_positions(self):
        """Joint angles as the encoders report them (with the perturbation's noise)."""
        return self._sensor_reading()[1].copy()

    def measured_foot_contacts(self):
        """Contact flags, delayed by up to the perturbation's jitter."""
        return self._sensor_reading()[2].copy()

    def _sensor_reading(self):
        """(tick, joint angles, contact flags): the sensors read once per control tick.

        A state published again for the same tick (the sim node re-sends it while it waits for
        a controller) is the same reading: drawn again, its noise and its contact delay took
        the generator's next numbers and pushed the contact history on, so that the same seed
        gave another run for every re-send, and how many there were depended on the machine's
        load (two graph campaigns of one seed differed from the first state on).
        """
        if self._reading is not None and self._reading[0] == self.tick:
            return self._reading
        q = self.joint_positions
        contacts = self.foot_contacts
        noise = 0.0 if self.perturbation is None else self.perturbation.joint_position_noise
        if noise > 0.0:
            q = q + self.rng.normal(0.0, noise, NUM_JOINTS)
        jitter = 0.0 if self.perturbation is None else self.perturbation.contact_jitter_s
        if jitter > 0.0:
            delay_ticks = int(self.rng.integers(
                0, 1 + int(jitter / (self.physics_dt * self.steps_per_tick))))
            self._contact_history.append(contacts)
            self._contact_history = self._contact_history[-(delay_ticks + 1) - 10:]
            contacts = self._contact_history[max(0, len(self._contact_history) - 1
                                                 - delay_ticks)]
        self._reading = (self.tick, q, np.asarray(contacts))
        return self._reading
