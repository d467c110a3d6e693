"""Schemas for the MCAP file: rosbag2's layout, and readable by mcap_ros2 and rosbags."""
import re
from pathlib import Path

import pytest
from mcap_ros2._dynamic import generate_dynamic
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from humanoid_recording.bag_reader import _rename_type, _rename_types_in_text, _needs_renaming
from humanoid_recording.message_definitions import (SEPARATOR, DefinitionError,
                                                    DefinitionLibrary, first_field_type,
                                                    parse_msg_dependencies, split_type_name)

# Every type the graph puts on a topic.
GRAPH_TYPES = [
    'humanoid_msgs/msg/JointCommand', 'humanoid_msgs/msg/RobotState',
    'humanoid_msgs/msg/ActuatorState', 'humanoid_msgs/msg/MotionPlan',
    'humanoid_msgs/msg/MpcSolution', 'humanoid_msgs/msg/ControlPhase',
    'sensor_msgs/msg/JointState', 'nav_msgs/msg/Odometry', 'sensor_msgs/msg/BatteryState',
    'rosgraph_msgs/msg/Clock', 'rcl_interfaces/msg/Log', 'rcl_interfaces/msg/ParameterEvent',
    'humanoid_msgs/action/ExecuteMotion_FeedbackMessage', 'action_msgs/msg/GoalStatusArray',
]
STAMPED = {'humanoid_msgs/msg/JointCommand', 'humanoid_msgs/msg/RobotState',
           'humanoid_msgs/msg/ActuatorState', 'humanoid_msgs/msg/MotionPlan',
           'humanoid_msgs/msg/MpcSolution', 'humanoid_msgs/msg/ControlPhase',
           'sensor_msgs/msg/JointState', 'nav_msgs/msg/Odometry',
           'sensor_msgs/msg/BatteryState'}


@pytest.fixture(scope='module')
def lib():
    return DefinitionLibrary()


def _msg_file(lib, pkg, name, ns='msg'):
    for prefix in lib.prefixes:
        path = Path(prefix) / 'share' / pkg / ns / f'{name}.msg'
        if path.is_file():
            return path.read_text()
    raise AssertionError(f'no {pkg}/{ns}/{name}.msg')


def test_joint_command_has_rosbag2_layout(lib):
    d = lib.definition('humanoid_msgs/msg/JointCommand')
    assert d.encoding == 'ros2msg' and d.has_header
    sections = d.text.split('\n' + SEPARATOR + '\n')
    # The type's own .msg text first, verbatim, then each dependency once, depth first.
    assert sections[0] == _msg_file(lib, 'humanoid_msgs', 'JointCommand')
    assert [s.splitlines()[0] for s in sections[1:]] == [
        'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    assert sections[1] == 'MSG: std_msgs/Header\n' + _msg_file(lib, 'std_msgs', 'Header')


def test_motion_plan_nests_plan_knot_and_stats_recursively_each_once(lib):
    text = lib.definition('humanoid_msgs/msg/MotionPlan').text
    headers = re.findall(r'^MSG: (\S+)$', text, flags=re.MULTILINE)
    assert len(headers) == len(set(headers))
    # Sorted at each level, depth first (rosbag2's std::set order), PlanKnot's own
    # dependencies right after it.
    assert headers == [
        'geometry_msgs/Point', 'geometry_msgs/Quaternion', 'geometry_msgs/Vector3',
        'humanoid_msgs/PlanKnot', 'geometry_msgs/Pose', 'geometry_msgs/Twist',
        'humanoid_msgs/PlanStats', 'std_msgs/Header', 'builtin_interfaces/Time']
    for sep_line in [ln for ln in text.splitlines() if ln.startswith('====')]:
        assert sep_line == '=' * 80


def test_feedback_message_is_built_from_the_action_file(lib):
    d = lib.definition('humanoid_msgs/action/ExecuteMotion_FeedbackMessage')
    sections = d.text.split('\n' + SEPARATOR + '\n')
    assert sections[0] == ('unique_identifier_msgs/UUID goal_id\n'
                           'ExecuteMotion_Feedback feedback\n')
    assert sections[1].startswith('MSG: humanoid_msgs/action/ExecuteMotion_Feedback\n')
    assert 'uint8 phase' in sections[1] and 'float64 motion_time' in sections[1]
    assert sections[2] == 'MSG: unique_identifier_msgs/UUID\n' + _msg_file(
        lib, 'unique_identifier_msgs', 'UUID')
    assert not d.has_header


@pytest.mark.parametrize('type_name', GRAPH_TYPES)
def test_every_graph_type_decodes_in_mcap_ros2_and_rosbags_with_rosidl_hash(lib, type_name):
    d = lib.definition(type_name)
    assert d.has_header == (type_name in STAMPED)
    # mcap_ros2 parses it (names it rejects, e.g. *_FeedbackMessage, renamed as bag_reader
    # does; the text is the same).
    name, text = type_name, d.text
    if _needs_renaming(name):
        name, text = _rename_type(name), _rename_types_in_text(text)
    assert name in generate_dynamic(name, text)
    # rosbags parses it and gets the same RIHS01 hash as rosidl: same fields, same types.
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(d.text, type_name))
    assert store.hash_rihs01(type_name) == lib.type_hash(type_name) != ''


def test_action_parts_and_service_parts_have_definitions(lib):
    for t in ('humanoid_msgs/action/ExecuteMotion_Goal',
              'humanoid_msgs/action/ExecuteMotion_Result',
              'humanoid_msgs/action/ExecuteMotion_SendGoal_Request',
              'humanoid_msgs/action/ExecuteMotion_GetResult_Response'):
        d = lib.definition(t)
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(d.text, t))
        assert store.hash_rihs01(t) == lib.type_hash(t)
    response = lib.definition('humanoid_msgs/srv/PlanMotion_Response').text
    # Bare types of a .srv mean the package's msg namespace: written qualified.
    assert 'humanoid_msgs/MotionPlan plan' in response
    assert 'MSG: humanoid_msgs/MotionPlan' in response


def test_unknown_types_and_bad_names_are_definition_errors(lib):
    with pytest.raises(DefinitionError):
        lib.definition('humanoid_msgs/msg/NoSuchThing')
    with pytest.raises(DefinitionError):
        lib.definition('not a type')
    with pytest.raises(DefinitionError):
        split_type_name('a/b/c/d')
    assert lib.type_hash('humanoid_msgs/msg/NoSuchThing') == ''


def test_helpers():
    assert split_type_name('std_msgs/Header') == ('std_msgs', 'msg', 'Header')
    # Constants before the header do not hide it (ControlPhase).
    assert first_field_type('uint8 STAND = 0\n# c\n\nstd_msgs/Header header\n') == \
        'std_msgs/Header'
    assert first_field_type('string s "a=b"\n') == 'string'
    assert parse_msg_dependencies('Foo[] a\nbar_msgs/Baz b\nstring<=3 c\nuint8 X=1\n',
                                  'pkg') == ['bar_msgs/Baz', 'pkg/Foo']


def test_idl_fallback_when_there_is_no_msg_file(tmp_path):
    share = tmp_path / 'share' / 'pkg_a' / 'msg'
    share.mkdir(parents=True)
    (share / 'Only.idl').write_text('#include "pkg_a/msg/Dep.idl"\nmodule pkg_a {};\n')
    (share / 'Dep.idl').write_text('module pkg_a { module msg { struct Dep {}; }; };\n')
    d = DefinitionLibrary([tmp_path]).definition('pkg_a/msg/Only')
    assert d.encoding == 'ros2idl'
    assert d.text.startswith(SEPARATOR + '\nIDL: pkg_a/msg/Only\n#include')
    assert '\n' + SEPARATOR + '\nIDL: pkg_a/msg/Dep\nmodule' in d.text
