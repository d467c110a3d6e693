"""Node parameters: declared from each yaml file, checked when set, refused atomically.

No running graph: the checks are pure (humanoid_description.parameters.ParameterCheck) and the
nodes are built in this process, their parameters set through rclpy's own set_parameters*.
"""
import math

import numpy as np
import pytest

from humanoid_description.parameters import ParameterCheck, Spec, check_value, yaml_parameters

NAN, INF = float('nan'), float('inf')


def node_specs():
    """(yaml file, node name, specs) of every node of the graph."""
    from humanoid_mpc.mpc_node import parameter_specs as mpc
    from humanoid_planner.planner_node import parameter_specs as planner
    from humanoid_recording.player_node import parameter_specs as player
    from humanoid_recording.recorder_node import parameter_specs as recorder
    from humanoid_sim.pd_stand_node import parameter_specs as pd_stand
    from humanoid_sim.sim_node import parameter_specs as sim
    from humanoid_wbic.config import parameter_specs as wbic
    from humanoid_executive.phase_manager_node import parameter_specs as phase_manager
    return [('sim.yaml', 'sim_node', sim()), ('planner.yaml', 'planner_node', planner()),
            ('mpc.yaml', 'mpc_node', mpc()), ('wbic.yaml', 'wbic_node', wbic()),
            ('phase_manager.yaml', 'phase_manager_node', phase_manager()),
            ('recording.yaml', 'recorder_node', recorder()),
            ('recording.yaml', 'player_node', player()),
            ('pd_stand.yaml', 'pd_stand_node', pd_stand())]


def test_value_checks():
    number = Spec('x', 0.0, 1.0)
    assert check_value('x', 0.5, number, 'float') == ''
    for bad, fragment in ((NAN, 'finite'), (INF, 'finite'), (-INF, 'finite'), (-0.1, '>= 0.0'),
                          (1.5, '<= 1.0'), ('a', 'a number'), (True, 'a number'),
                          (None, 'a number')):
        assert fragment in check_value('x', bad, number, 'float'), bad
    assert '> 0.0' in check_value('x', 0.0, Spec('x', 0.0, 1.0, open_low=True), 'float')
    assert 'an integer' in check_value('n', 1.5, Spec('n', 0, 10), 'int')
    vector = Spec('v', 0.0, None, length=3)
    assert check_value('v', [1.0, 2.0, 3.0], vector, 'float[]') == ''
    assert '3 entries' in check_value('v', [1.0, 2.0], vector, 'float[]')
    assert 'finite' in check_value('v', [1.0, NAN, 3.0], vector, 'float[]')
    assert 'a list' in check_value('v', 1.0, vector, 'float[]')
    names = Spec('s', choices=('a', 'b'), min_length=1)
    assert check_value('s', ['a'], names, 'str[]') == ''
    assert 'one of' in check_value('s', ['c'], names, 'str[]')
    assert 'at least 1' in check_value('s', [], names, 'str[]')


def test_a_change_with_one_bad_value_is_refused_whole():
    derived = []

    def derive(values):
        if values['low'] > values['high']:
            raise ValueError('low must be <= high')
        derived.append(dict(values))
        return values['high'] - values['low']
    check = ParameterCheck({'low': 0.0, 'high': 1.0, 'fixed': 'a'},
                           {'low': Spec('l', 0.0, 10.0), 'high': Spec('h', 0.0, 10.0),
                            'fixed': Spec('f', read_only=True)}, derive)
    before = dict(check.values)
    for change, fragment in (({'low': 0.5, 'high': NAN}, 'finite'),
                             ({'low': 5.0, 'high': 2.0}, 'low must be <= high'),
                             ({'low': 0.5, 'fixed': 'b'}, 'read at start only'),
                             ({'low': 0.5, 'nonsense': 1.0}, 'unknown parameter')):
        values, result, reason = check.check(change)
        assert values is None and result is None and fragment in reason, change
        assert check.values == before
    calls = len(derived)
    values, result, reason = check.check({'low': 0.25, 'high': 2.0})
    assert reason == '' and result == 1.75 and values['low'] == 0.25
    assert len(derived) == calls + 1           # derived from the good values only


@pytest.mark.parametrize('file_name, node_name, specs', node_specs(),
                         ids=[n for _, n, _ in node_specs()])
def test_every_yaml_value_has_a_spec_and_passes_it(file_name, node_name, specs):
    values = yaml_parameters(file_name, node_name)
    check = ParameterCheck(values, specs)   # raises on a value without a spec or out of range
    assert set(check.defaults) == set(values)
    for name, spec in specs.items():
        assert spec.description, name
        kind = check.kinds[name]
        if kind in ('float', 'int', 'float[]', 'int[]'):
            assert spec.low is not None or spec.high is not None, f'{node_name} {name}: no range'
            descriptor = check.descriptor(name)
            if kind == 'float' and spec.high is not None:
                assert descriptor.floating_point_range, name
            # A number parameter refuses NaN and inf.
            probe = NAN if kind.startswith('float') else 1.5
            probe = [probe] * (spec.length or 1) if kind.endswith('[]') else probe
            assert check_value(name, probe, spec, kind), f'{node_name} {name} took {probe}'


@pytest.fixture(scope='module')
def ros():
    import rclpy
    rclpy.init()
    yield rclpy
    rclpy.shutdown()


def _set(node, atomically=False, **values):
    from rclpy.parameter import Parameter
    parameters = [Parameter(name.replace('__', '.'), value=value)
                  for name, value in values.items()]
    if atomically:
        return [node.set_parameters_atomically(parameters)]
    return node.set_parameters(parameters)


def test_wbic_refuses_non_finite_stand_targets_and_keeps_its_config(ros):
    from humanoid_wbic.wbic_node import WbicNode
    node = WbicNode()
    try:
        config = node.controller.config
        for value in (NAN, INF, -INF, 0.5):
            result, = _set(node, stand__com_height=value)
            assert not result.successful, value
            result, = _set(node, stand__com_offset_x=value)
            assert not result.successful, value
        assert node.controller.config is config
        # Atomic: a good and a bad value together change nothing.
        result, = _set(node, atomically=True, stand__com_height=-0.05,
                       stand__joint_kp=[1.0] * 3)
        assert not result.successful and '16 entries' in result.reason
        assert node.get_parameter('stand.com_height').value == 0.0
        assert node.controller.config is config
        result, = _set(node, actuator_config='other.yaml')
        assert not result.successful and 'read-only' in result.reason
        # A good change rebuilds the controller's config from all the values.
        result, = _set(node, stand__com_height=-0.05)
        assert result.successful
        assert node.controller.config.stand_com_height == -0.05
        assert node.controller.config.phases['takeoff'].task_kp['com_position'][0] == 400.0
        descriptor = node.describe_parameter('stand.com_height')
        assert descriptor.floating_point_range and descriptor.description
    finally:
        node.destroy_node()


def test_wbic_references_made_non_finite_start_again(ros):
    from humanoid_wbic.wbic_node import WbicNode
    node = WbicNode()
    try:
        controller = node.controller
        controller._com_height_ref = NAN
        controller._posture_ref = np.full(16, NAN)
        controller.configure(controller.config)
        assert controller._com_height_ref is None and controller._posture_ref is None
        controller._com_height_ref = 0.6
        controller.restart_references()
        assert controller._com_height_ref is None
    finally:
        node.destroy_node()


def test_sim_start_only_parameters_are_read_only_and_live_ones_checked(ros):
    from humanoid_sim.sim_node import SimNode
    node = SimNode()
    try:
        for name, value in (('ground_friction', -1.0), ('ground_friction', 0.9),
                            ('scene', 'table'), ('physics_rate_hz', 2000.0), ('seed', 3),
                            ('perturb', True), ('lock_step', False)):
            result, = _set(node, **{name: value})
            assert not result.successful, (name, value)
        assert node.get_parameter('ground_friction').value == 0.8
        kd = node._live['damping_kd']
        result, = _set(node, atomically=True, damping_kd=2.0, no_command_damping_s=NAN)
        assert not result.successful and node._live['damping_kd'] == kd
        result, = _set(node, damping_kd=2.0)
        assert result.successful and node._live['damping_kd'] == 2.0
        assert node.describe_parameter('ground_friction').read_only
    finally:
        node.destroy_node()


def test_phase_manager_mpc_planner_refuse_bad_values(ros):
    from humanoid_mpc.mpc_node import MpcNode
    from humanoid_planner.planner_node import PlannerNode
    from humanoid_executive.phase_manager_node import PhaseManagerNode
    nodes = [PhaseManagerNode(), MpcNode(), PlannerNode()]
    try:
        manager, mpc, planner = nodes
        machine = manager.machine.config
        for change in ({'fallen_height_m': 0.0}, {'stale_state_s': NAN},
                       {'plan_consumers': ['']}, {'landing_min_contacts': 5},
                       {'watchdog_period_s': 0.02}):
            result, = _set(manager, **change)
            assert not result.successful, change
        assert manager.machine.config is machine
        result, = _set(manager, fallen_height_m=0.25)
        assert result.successful and manager.machine.config.fallen_height_m == 0.25
        config = mpc.landing.config
        for change in ({'q_diag': [1.0] * 3}, {'f_z_min': 900.0}, {'mu': INF},
                       {'discretisation': 'rk4'}, {'horizon': 0}):
            result, = _set(mpc, **change)
            assert not result.successful, change
        assert mpc.landing.config is config
        settings = planner._planner.settings
        for change in ({'time_limit_s': NAN}, {'friction_coefficient': -1.0},
                       {'queue_size': 3}, {'weights__cam': INF}):
            result, = _set(planner, **change)
            assert not result.successful, change
        assert planner._planner.settings is settings
        result, = _set(planner, time_limit_s=60.0)
        assert result.successful and planner._planner.settings.time_limit_s == 60.0
    finally:
        for node in nodes:
            node.destroy_node()


def test_file_values_are_the_code_defaults():
    """The classes' defaults are the yaml's (no second copy of a number)."""
    from humanoid_planner.planner import PlannerSettings
    from humanoid_executive import phase_machine as pm
    from humanoid_wbic.config import DEFAULTS, NODE_ONLY_PARAMETERS
    planner = yaml_parameters('planner.yaml', 'planner_node')
    settings = PlannerSettings()
    for name in PlannerSettings.scalar_names():
        assert math.isclose(getattr(settings, name), planner[name]), name
    assert settings.time_limit_s == planner['time_limit_s']
    machine = yaml_parameters('phase_manager.yaml', 'phase_manager_node')
    for name, value in pm.PhaseMachineConfig().__dict__.items():
        assert value == machine[name], name
    wbic = yaml_parameters('wbic.yaml', 'wbic_node')
    assert {k: v for k, v in wbic.items() if k not in NODE_ONLY_PARAMETERS} == DEFAULTS
