"""Dev tool: in-process closed loop (no ROS graph): sim + phase machine + WBIC + landing MPC.

python scripts/closed_loop_rollout.py MOTION [--mode aakd] [--replan] [--set wbic.key=value ...] [--mpc key=val]
"""
import argparse
import math
import os
import pickle
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
import numpy as np
import yaml

from humanoid_actuators import load_default_battery, load_default_model
from humanoid_description.model import load_pinocchio_model, scene_surface_height
from humanoid_mpc.config import MpcConfig
from humanoid_mpc.landing_qp import LandingMpc, NoContactError
from humanoid_mpc.mpc_node import LumpedMassEstimator, _config_defaults, MpcNode
from humanoid_mpc.reference import LandingReference
from humanoid_msgs.msg import RobotState
from humanoid_planner.conversion import plan_to_msg
from humanoid_sim.sim_node import _fill_pose, _fill_vector
from humanoid_sim.simulator import HumanoidSimulator, JointCommandArrays
from humanoid_wbic import phase_machine as pm
from humanoid_wbic.config import controller_config, flatten_ros_parameters
from humanoid_wbic.controller import WbicController
from humanoid_wbic.messages import mpc_from_msg, plan_from_msg, state_from_msg

ROOT = '/work/main'


def parse_value(text):
    try:
        return yaml.safe_load(text)
    except Exception:
        return text


def get_plan(motion, mode, replan, params):
    os.makedirs('/tmp/plans', exist_ok=True)
    key = '_'.join(f'{k}{v}' for k, v in params.items())
    path = f'/tmp/plans/{motion}_{mode}{key}.pkl'
    if os.path.exists(path) and not replan:
        return pickle.load(open(path, 'rb'))
    from humanoid_planner.planner import Planner, PlannerSettings
    from humanoid_planner.planner_node import PlannerNode
    raw = yaml.safe_load(open(f'{ROOT}/config/planner.yaml'))['planner_node']['ros__parameters']
    vals = {k: v for k, v in raw.items() if k in PlannerSettings.scalar_names()}
    vals['weights'] = raw['weights']
    settings = PlannerNode._settings_from({**{k: getattr(PlannerSettings(), k) for k in PlannerSettings.scalar_names()}, **vals})
    t0 = time.time()
    plan = Planner(settings).plan(motion, mode, tuple(params), tuple(float(v) for v in params.values()))
    s = plan.stats
    print(f'plan {motion} {mode}: {time.time() - t0:.1f} s, status {s.solver_status}, '
          f'ratio {s.max_torque_ratio:.3f}', flush=True)
    if s.solver_status == 'Solve_Succeeded':
        pickle.dump(plan, open(path, 'wb'))
    return plan


def state_msg(sim):
    state = RobotState()
    t = sim.time
    state.header.stamp.sec = int(math.floor(t))
    state.header.stamp.nanosec = int(round((t - math.floor(t)) * 1e9))
    state.control_tick = sim.tick
    _fill_pose(state.base_pose, sim.base_position, sim.base_quaternion_wxyz)
    _fill_vector(state.base_twist.linear, sim.base_linear_velocity_world)
    _fill_vector(state.base_twist.angular, sim.base_angular_velocity_world)
    state.joint_position = sim.measured_joint_positions().tolist()
    state.joint_velocity = sim.joint_velocities.tolist()
    state.foot_contact = [bool(c) for c in sim.measured_foot_contacts()]
    state.foot_normal_force = sim.foot_normal_forces.tolist()
    others = sim.non_foot_contacts()
    state.non_foot_contact = bool(others)
    state.non_foot_contact_bodies = others
    return state


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('motion')
    ap.add_argument('--mode', default='aakd')
    ap.add_argument('--replan', action='store_true')
    ap.add_argument('--set', action='append', default=[])
    ap.add_argument('--mpc', action='append', default=[])
    ap.add_argument('--param', action='append', default=[])
    ap.add_argument('--stand', type=float, default=0.5)
    ap.add_argument('--after', type=float, default=2.5)
    ap.add_argument('--log', default='')
    a = ap.parse_args()
    params = {p.split('=')[0]: float(p.split('=')[1]) for p in a.param}
    plan = get_plan(a.motion, a.mode, a.replan, params)
    plan_data = plan_from_msg(plan_to_msg(plan))
    act = load_default_model()
    height = scene_surface_height(plan.scene, plan.scene_height or None)
    sim = HumanoidSimulator(act, load_default_battery(), plan.scene, height or None)
    sim.reset('stand')
    model = load_pinocchio_model(armature=act.reflected_inertia)
    wparams = flatten_ros_parameters(yaml.safe_load(open(f'{ROOT}/config/wbic.yaml')))
    for s in a.set:
        k, v = s.split('=', 1)
        wparams[k] = parse_value(v)
    ctrl = WbicController(model, controller_config(wparams))
    ctrl.set_plan(plan_data)
    mvalues = _config_defaults()
    for s in a.mpc:
        k, v = s.split('=', 1)
        mvalues[k] = parse_value(v)
    mvalues['q_diag'] = tuple(mvalues['q_diag'])
    mvalues['body_inertia'] = tuple(mvalues['body_inertia'])
    mconfig = MpcConfig.from_parameters(mvalues)
    estimator = LumpedMassEstimator(load_pinocchio_model(act.reflected_inertia))
    machine = pm.PhaseMachine(pm.PhaseMachineConfig())
    mpc = reference = None
    next_solve = None
    last_euler = None
    mpc_time = None
    started = False
    log = []
    t_end = None
    wall0 = time.time()
    while True:
        t = sim.time
        msg = state_msg(sim)
        if not started and t >= a.stand:
            tr, why = machine.execute(a.motion, plan_data.liftoff_time, plan_data.touchdown_time, t)
            print('execute', why or tr.cause, flush=True)
            started = True
        o = msg.base_pose.orientation
        inputs = pm.PhaseInputs(
            time=t, state_time=t, contacts=tuple(msg.foot_contact),
            torso_up_z=1.0 - 2.0 * (o.x * o.x + o.y * o.y),
            base_height=msg.base_pose.position.z - height,
            linear_speed=float(np.linalg.norm(sim.base_linear_velocity_world)),
            angular_speed=float(np.linalg.norm(sim.base_angular_velocity_world)),
            non_foot_contact=bool(msg.non_foot_contact),
            non_foot_bodies=tuple(msg.non_foot_contact_bodies), mpc_time=mpc_time,
            normal_forces=tuple(msg.foot_normal_force))
        tr = machine.step(inputs)
        if tr is not None:
            print(f'{t:.3f} -> {tr.name}: {tr.cause}', flush=True)
            if tr.phase == pm.LANDING:
                reference = None
                next_solve = None
            if machine.motion is not None and machine.motion.outcome and t_end is None:
                t_end = t + 0.5
        ctrl.set_phase(machine.phase, machine.phase_start, a.motion)
        # MPC (as mpc_node)
        if machine.phase == pm.LANDING and (next_solve is None or t >= next_solve - 1e-6):
            x, contacts, _ = estimator.estimate(msg, last_euler)
            mask = np.ones(4, dtype=bool)
            if reference is None:
                inertia = estimator.body_inertia(msg)
                values = dict(mvalues)
                values['body_inertia'] = (inertia[0, 0], inertia[1, 1], inertia[2, 2],
                                          inertia[0, 1], inertia[0, 2], inertia[1, 2])
                values['mass'] = float(sum(i.mass for i in estimator.model.inertias))
                mpc = LandingMpc(MpcConfig.from_parameters(values))
                reference = LandingReference(x, mconfig.height_offset, mconfig.pitch_limit)
            period = 1.0 / mconfig.rate_hz
            next_solve = t + period if next_solve is None else next_solve + period
            try:
                sol = mpc.solve(x, contacts, mask, reference.trajectory(contacts, mconfig.horizon))
                last_euler = x[0:3]
                smsg = MpcNode._message(None, msg, mask, sol)
                data = mpc_from_msg(smsg)
                ctrl.set_mpc(data)
                if data.success:
                    mpc_time = t
            except (NoContactError, ValueError) as e:
                print('mpc', e)
        state = state_from_msg(msg)
        cmd = ctrl.compute(state, t)
        sim.set_command(JointCommandArrays(cmd.q_des, cmd.qd_des, cmd.tau_ff, cmd.kp, cmd.kd)) \
            if cmd.mode == 0 else sim.set_command(JointCommandArrays(
                cmd.q_des, cmd.qd_des, np.zeros(16), np.zeros(16), cmd.kd))
        if machine.phase == pm.LANDING and sim.tick % 10 == 0 and os.environ.get('DBG'):
            pts = ctrl.dyn.contact_positions()
            res = ctrl.last_result
            fz = res.reaction_force[:, 2].round(0) if res is not None else None
            mf = ctrl.mpc.contact_force[0][:, 2].round(0) if ctrl.mpc is not None else None
            xs = ctrl.mpc.predicted(0.0) if ctrl.mpc is not None else np.zeros(12)
            print(f'{t:.3f} {cmd.source[:40]} x {pts[:, 0].round(3)} com {ctrl.dyn.com.round(3)} ref {xs[3:6].round(3)} pitch ref {xs[1]:.2f} sens {np.array(msg.foot_contact).astype(int)} F {np.round(sim.foot_normal_forces)} wbicFz {fz} mpcFz {mf}', flush=True)
        sim.clear_step_counters()
        sim.step_tick()
        R = sim.base_rotation
        log.append(np.r_[t, machine.phase, sim.base_position, sim.com_position,
                         sim.base_linear_velocity_world, sim.base_angular_velocity_world,
                         R.ravel(), sim.foot_contacts, sim.foot_normal_forces,
                         sim.tau_requested, sim.tau_applied, sim.joint_positions,
                         sim.steps_any_saturated, sim.bus_voltage, cmd.q_des])
        if t_end is not None and t >= t_end:
            break
        if started and t > a.stand + plan_data.touchdown_time + a.after:
            break
        if machine.phase in pm.TERMINAL and t_end is None:
            t_end = t + 0.3
    L = np.array(log)
    wall = time.time() - wall0
    m = machine.motion
    print(f'outcome {m.outcome} {m.message!r}; sim {sim.time:.2f} s in {wall:.1f} s wall '
          f'(RTF {sim.time / wall:.2f})')
    # summary
    t = L[:, 0]
    phase = L[:, 1]
    R = L[:, 14:23].reshape(-1, 3, 3)
    tilt = np.arccos(np.clip(R[:, 2, 2], -1, 1))
    yaw = np.unwrap(np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    # pitch rotation: integrate body angular velocity y
    wy = L[:, 11:14]
    rot = np.cumsum(wy, axis=0) * 0.002
    td = np.where(phase == pm.LANDING)[0]
    to = np.where(phase == pm.TAKEOFF)[0]
    print('integrated world rotation xyz (deg):', np.degrees(rot[-1]).round(1),
          ' yaw change', np.degrees(yaw[-1] - yaw[0]).round(1))
    print('base start', L[0, 2:5].round(3), 'end', L[-1, 2:5].round(3), 'com end', L[-1, 5:8].round(3))
    if len(to):
        print(f'takeoff: saturated steps {L[to, 79].sum():.0f} of {2 * len(to)} '
              f'({100 * L[to, 79].sum() / (2 * len(to)):.1f} %), min bus {L[:, 80].min():.1f} V')
    if len(td):
        k = td[0]
        after = slice(k, None)
        print(f'touchdown t {t[k]:.3f}; max tilt after {tilt[after].max():.2f}; end tilt {tilt[-1]:.2f};'
              f' min base z after {L[after, 4].min():.3f}; end speed {np.linalg.norm(L[-1, 8:11]):.2f}')
    if a.log:
        np.save(a.log, L)


if __name__ == '__main__':
    main()
