"""Couplings across nodes that their files only state in comments, checked.

Each number here is read from its one source (the yaml files, the .msg files, the model); a
change that breaks a coupling fails here, naming both ends.
"""
import ast
import os
import re

import pytest
import yaml

from humanoid_description import graph
from humanoid_description.parameters import yaml_parameters

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
MSG_DIR = os.path.join(ROOT, 'src', 'humanoid_msgs', 'msg')


def params(file_name, node):
    return yaml_parameters(file_name, node)


def motion_frictions():
    with open(os.path.join(ROOT, 'config', 'motions.yaml')) as stream:
        motions = yaml.safe_load(stream)['motions']
    return {name: spec['friction_coefficient'] for name, spec in motions.items()
            if 'friction_coefficient' in spec}


def test_friction_ordering_planner_below_controllers_below_the_ground():
    """The plan leaves the controllers friction to correct with, and the controllers never
    ask more of the ground than its least friction (planner 0.4-0.5 < WBIC, MPC 0.6 <= sim
    0.6-1.0)."""
    planner = [params('planner.yaml', 'planner_node')['friction_coefficient'],
               *motion_frictions().values()]
    wbic = params('wbic.yaml', 'wbic_node')['mu']
    mpc = params('mpc.yaml', 'mpc_node')['mu']
    sim = params('sim.yaml', 'sim_node')
    least_ground = min(sim['perturb_friction_min'], sim['ground_friction'])
    assert max(planner) < wbic, f'planner mu {max(planner)} must stay below the WBIC {wbic}'
    assert max(planner) < mpc, f'planner mu {max(planner)} must stay below the MPC {mpc}'
    assert wbic <= least_ground, f'WBIC mu {wbic} above the least ground friction'
    assert mpc <= least_ground, f'MPC mu {mpc} above the least ground friction'
    assert sim['perturb_friction_min'] <= sim['ground_friction'] <= sim['perturb_friction_max']


def test_heights_a_planned_stance_or_landing_never_reads_fallen():
    fallen = params('phase_manager.yaml', 'phase_manager_node')['fallen_height_m']
    stance = params('planner.yaml', 'planner_node')['min_stance_base_height']
    assert stance > fallen, (f'planner min_stance_base_height {stance} must be above the '
                             f'phase manager fallen_height_m {fallen}')
    with open(os.path.join(ROOT, 'config', 'motions.yaml')) as stream:
        terminal = yaml.safe_load(stream)['terminal']
    assert terminal['min_touchdown_com_height'] > fallen


def test_shared_floors_and_staleness_are_one_value():
    planner = params('planner.yaml', 'planner_node')
    wbic = params('wbic.yaml', 'wbic_node')
    mpc = params('mpc.yaml', 'mpc_node')
    manager = params('phase_manager.yaml', 'phase_manager_node')
    assert planner['max_flight_hip_adduction'] == wbic['flight.max_hip_adduction']
    assert wbic['stale_state_s'] == mpc['stale_state_s'] == manager['stale_state_s']
    # The WBIC's MPC age and the phase manager's MPC timeout are one limit.
    assert wbic['mpc_max_age_s'] == manager['mpc_timeout_s']


def msg_constants(name):
    """{NAME: value} of the constants of a humanoid_msgs .msg file."""
    constants = {}
    with open(os.path.join(MSG_DIR, f'{name}.msg')) as stream:
        for line in stream:
            match = re.match(r'\s*u?int\d+\s+([A-Z_]+)\s*=\s*(\d+)', line)
            if match:
                constants[match.group(1)] = int(match.group(2))
    return constants


def test_phase_and_mode_constants_are_the_messages():
    from humanoid_description import phases as pm
    from humanoid_executive import phase_machine
    from humanoid_wbic import controller
    phases = msg_constants('ControlPhase')
    assert len(phases) == len(pm.PHASE_NAMES) == 6
    for name, value in phases.items():
        assert getattr(pm, name) == value, name
        assert pm.PHASE_NAMES[value] == name
        # The executive switches the very constants the controllers act on.
        assert getattr(phase_machine, name) is getattr(pm, name)
    modes = msg_constants('JointCommand')
    assert modes == {'MODE_TRACK': 0, 'MODE_DAMPING': 1}
    assert (controller.MODE_TRACK, controller.MODE_DAMPING) == (modes['MODE_TRACK'],
                                                                modes['MODE_DAMPING'])
    msg = pytest.importorskip('humanoid_msgs.msg')
    for name, value in phases.items():
        assert getattr(msg.ControlPhase, name) == value
    for name, value in modes.items():
        assert getattr(msg.JointCommand, name) == value


def test_plan_consumers_are_the_nodes_that_acknowledge():
    consumers = params('phase_manager.yaml', 'phase_manager_node')['plan_consumers']
    assert sorted(consumers) == ['mpc_node', 'wbic_node']
    for package, module in (('humanoid_wbic', 'wbic_node'), ('humanoid_mpc', 'mpc_node')):
        with open(os.path.join(ROOT, 'src', package, package, f'{module}.py')) as stream:
            source = stream.read()
        assert f"super().__init__('{module}')" in source and 'plan_ack_message' in source


def test_one_gravity():
    pytest.importorskip('mujoco')
    import pinocchio  # noqa: F401
    from humanoid_actuators import load_default_model
    from humanoid_description.model import GRAVITY, build_mujoco_spec, load_pinocchio_model
    from humanoid_mpc.lumped_mass import STANDARD_GRAVITY
    from humanoid_planner import layout
    from humanoid_wbic import controller
    model = build_mujoco_spec('flat', None, {
        'armature': load_default_model().reflected_inertia,
        'damping': load_default_model().damping,
        'friction': load_default_model().friction}, 0.8, 0.001).compile()
    assert tuple(model.opt.gravity) == (0.0, 0.0, -GRAVITY)
    assert tuple(load_pinocchio_model().gravity.linear) == (0.0, 0.0, -GRAVITY)
    assert layout.GRAVITY == STANDARD_GRAVITY == controller.GRAVITY == GRAVITY
    from humanoid_mpc.config import load_mpc_config
    assert load_mpc_config(os.path.join(ROOT, 'config', 'mpc.yaml')).gravity == GRAVITY


def _sources():
    for folder in ('src', 'scripts'):
        for directory, _, files in os.walk(os.path.join(ROOT, folder)):
            for name in files:
                if name.endswith('.py') and '/build/' not in directory:
                    yield os.path.join(directory, name)


def test_topic_and_service_names_come_from_one_module():
    names = {value for key, value in vars(graph).items()
             if key.isupper() and isinstance(value, str) and value.startswith('/')}
    assert {'/robot_state', '/joint_command', '/sim/reset'} <= names
    literal = []
    for path in _sources():
        if path.endswith(os.path.join('humanoid_description', 'graph.py')):
            continue
        with open(path) as stream:
            tree = ast.parse(stream.read(), path)
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and node.value in names:
                literal.append(f'{os.path.relpath(path, ROOT)}:{node.lineno} {node.value}')
    assert not literal, 'topic names written out instead of humanoid_description.graph:\n' + \
        '\n'.join(literal)
