"""The one robot description: mass, split, joint order, MuJoCo and Pinocchio agreement."""
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from humanoid_actuators import load_default_model
from humanoid_description.joints import CONTACT_NAMES, JOINT_NAMES, NUM_JOINTS
from humanoid_description.model import (build_mujoco_spec, load_pinocchio_model,
                                        scene_surface_height)

TORSO_GROUP = ('base', 'hip_yaw_link', 'hip_abad_link', 'shoulder_link')
LEG_GROUP = ('upper_leg', 'lower_leg', 'foot')
ARM_GROUP = ('upper_arm', 'lower_arm')


@pytest.fixture(scope='module')
def pin_model():
    return load_pinocchio_model()


@pytest.fixture(scope='module')
def mj_model():
    return build_mujoco_spec('flat').compile()


def test_joint_order_and_count(pin_model, mj_model):
    assert NUM_JOINTS == 16  # the paper's 5-DoF legs and 3-DoF arms
    assert tuple(pin_model.names[2:]) == JOINT_NAMES
    names = tuple(mj_model.joint(i).name for i in range(1, mj_model.njnt))
    assert names == JOINT_NAMES
    assert tuple(mj_model.actuator(i).name for i in range(mj_model.nu)) == JOINT_NAMES
    for name in CONTACT_NAMES:
        assert pin_model.existFrame(name)


def test_total_mass_and_split(pin_model, mj_model):
    total = sum(inertia.mass for inertia in pin_model.inertias)
    assert total == pytest.approx(21.0, abs=0.5)
    groups = {'torso': 0.0, 'leg': 0.0, 'arm': 0.0}
    for body in range(1, mj_model.nbody):
        name = mj_model.body(body).name
        mass = float(mj_model.body_mass[body])
        if name == 'base' or name.endswith(TORSO_GROUP[1:]):
            groups['torso'] += mass
        elif name.endswith(LEG_GROUP):
            groups['leg'] += mass
        elif name.endswith(ARM_GROUP):
            groups['arm'] += mass
        else:
            assert mass == 0.0, f'body {name} has mass but no group'
    assert sum(groups.values()) == pytest.approx(total, rel=1e-6)
    assert 100 * groups['torso'] / total == pytest.approx(75.6, abs=2.0)
    assert 100 * groups['leg'] / total == pytest.approx(22.5, abs=2.0)
    assert 100 * groups['arm'] / total == pytest.approx(1.9, abs=2.0)


def _mujoco_qpos(pin_q):
    """Pinocchio q (xyz, quat xyzw, joints) to MuJoCo qpos (xyz, quat wxyz, joints)."""
    qpos = np.empty(7 + NUM_JOINTS)
    qpos[0:3] = pin_q[0:3]
    qpos[3] = pin_q[6]
    qpos[4:7] = pin_q[3:6]
    qpos[7:] = pin_q[7:]
    return qpos


def test_mujoco_and_pinocchio_agree(pin_model, mj_model):
    rng = np.random.default_rng(7)
    pin_data = pin_model.createData()
    mj_data = mujoco.MjData(mj_model)
    assert mujoco.mj_getTotalmass(mj_model) == pytest.approx(
        sum(i.mass for i in pin_model.inertias), rel=1e-9)
    for _ in range(3):
        q = pin.randomConfiguration(pin_model, np.r_[-np.ones(3), -np.ones(4),
                                                     pin_model.lowerPositionLimit[7:]],
                                    np.r_[np.ones(3), np.ones(4),
                                          pin_model.upperPositionLimit[7:]])
        q[0:3] = rng.uniform(-1, 1, 3)
        mj_data.qpos[:] = _mujoco_qpos(q)
        mujoco.mj_forward(mj_model, mj_data)
        com_pin = pin.centerOfMass(pin_model, pin_data, q)
        np.testing.assert_allclose(mj_data.subtree_com[1], com_pin, atol=1e-9)
        mass_pin = pin.crba(pin_model, pin_data, q)
        mass_pin = np.triu(mass_pin) + np.triu(mass_pin, 1).T
        mass_mj = np.zeros((mj_model.nv, mj_model.nv))
        mujoco.mj_fullM(mj_model, mass_mj, mj_data.qM)
        # Both use the base's local frame for the free joint's angular velocity; MuJoCo's
        # linear velocity is in the world frame, Pinocchio's in the local frame.
        rotation = pin.Quaternion(q[3:7]).matrix()
        transform = np.eye(mj_model.nv)
        transform[0:3, 0:3] = rotation.T  # v_local = R^T v_world
        mass_from_mj = transform.T @ mass_pin @ transform
        np.testing.assert_allclose(mass_mj, mass_from_mj, atol=1e-8)


def test_armature_from_actuator_model(pin_model):
    actuators = load_default_model()
    model = load_pinocchio_model(actuators.reflected_inertia)
    np.testing.assert_allclose(model.armature[6:], actuators.reflected_inertia)
    spec = build_mujoco_spec('flat', None, {'armature': actuators.reflected_inertia,
                                            'damping': actuators.damping,
                                            'friction': actuators.friction})
    mj_model = spec.compile()
    np.testing.assert_allclose(mj_model.dof_armature[6:], actuators.reflected_inertia)


def test_scenes_and_bad_scene():
    for scene in ('flat', 'platform', 'table'):
        model = build_mujoco_spec(scene).compile()
        assert model.nsensor == 4
    assert scene_surface_height('platform') == pytest.approx(0.4)
    assert scene_surface_height('table', 0.3) == pytest.approx(0.3)
    with pytest.raises(ValueError, match='unknown scene'):
        build_mujoco_spec('moon')
    with pytest.raises(ValueError, match='outside'):
        scene_surface_height('table', 2.0)
