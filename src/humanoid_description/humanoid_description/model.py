"""Loaders of the one robot description for Pinocchio and MuJoCo.

Both load urdf/mit_humanoid.urdf; MuJoCo additionally gets what a URDF cannot say (free joint,
touch sensors, torque actuators, joint armature / damping / friction from the actuator config,
collision filtering, the scene) through mujoco.MjSpec, so there is no second hand-kept copy.
"""
import os

import numpy as np

from humanoid_description.joints import (BASE_LINK, CONTACT_NAMES, FOOT_LINKS, JOINT_NAMES,
                                         NUM_JOINTS)

SCENES = ('flat', 'platform', 'table')
# m/s^2, the one gravity of the project: MuJoCo's default opt.gravity, which the sim's model
# keeps, and Pinocchio's model.gravity (test_invariants checks both).
GRAVITY = 9.81

# Collision bits (MuJoCo: two geoms collide if contype1 & conaffinity2 or contype2 &
# conaffinity1). Legs collide with the world and with the other leg; torso and arms with the
# world only (the torso box overlaps the hip actuators by design, as on the public model).
_WORLD_BIT, _LEFT_LEG_BIT, _RIGHT_LEG_BIT, _BODY_BIT = 1, 2, 4, 8

# Touch-sensor zone around each toe/heel box: the box plus a margin, so that every contact of
# that box lands inside the site (MuJoCo's touch sensor sums normal forces in the site volume).
_TOUCH_MARGIN = 0.01


def description_dir():
    """Directory of the humanoid_description package data (urdf/)."""
    here = os.path.dirname(os.path.abspath(__file__))
    source = os.path.normpath(os.path.join(here, '..'))
    if os.path.isdir(os.path.join(source, 'urdf')):
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return get_package_share_directory('humanoid_description')
    except (ImportError, LookupError) as error:
        raise FileNotFoundError('cannot find the humanoid_description urdf/ folder') from error


def urdf_path():
    """Path of the one robot description."""
    return os.path.join(description_dir(), 'urdf', 'mit_humanoid.urdf')


def load_pinocchio_model(armature=None):
    """Pinocchio model with a free-flyer root; joint order checked against JOINT_NAMES.

    armature: optional (NUM_JOINTS,) reflected rotor inertia to put in model.armature.
    Pinocchio's configuration is [base xyz, base quaternion xyzw, joints]; velocity
    [base linear (local), base angular (local), joints].
    """
    import pinocchio as pin
    model = pin.buildModelFromUrdf(urdf_path(), pin.JointModelFreeFlyer())
    names = tuple(model.names[2:])
    if names != JOINT_NAMES:
        raise ValueError(f'URDF joint order {names} differs from JOINT_NAMES {JOINT_NAMES}')
    if armature is not None:
        armature = np.asarray(armature, dtype=float)
        if armature.shape != (NUM_JOINTS,):
            raise ValueError(f'armature must have shape ({NUM_JOINTS},), not {armature.shape}')
        model.armature[6:] = armature
    return model


def contact_frame_names():
    """Pinocchio/URDF frame names of the four contact points, in contact order."""
    return CONTACT_NAMES


def _contact_offsets(model_pin=None):
    """Contact points in their foot frames, read from the URDF's fixed joints."""
    import pinocchio as pin
    model = model_pin or load_pinocchio_model()
    offsets = {}
    for name in CONTACT_NAMES:
        frame = model.frames[model.getFrameId(name, pin.FrameType.BODY)]
        offsets[name] = np.array(frame.placement.translation)
    return offsets


# Contact stiffness: MuJoCo's solref time constant (s, critically damped) of every geom. Its
# default, 0.02 s, let the feet sink 5-7 cm into the ground at a flip's 2.2 m/s touchdown (the
# lower legs then reached the floor); a floor under a rubber foot pad gives a few mm. 0.005 s
# (5 physics steps; MuJoCo wants >= 2 for stability) sinks them <= 1 cm there, 1 mm standing.
CONTACT_TIME_CONSTANT_S = 0.005


def route_mujoco_warnings():
    """Send MuJoCo's warnings to stderr (a node's log) instead of MUJOCO_LOG.TXT.

    Without a handler MuJoCo appends each warning (an unstable simulation's 'Nan, Inf or huge
    value in QACC', say) to MUJOCO_LOG.TXT in the process's working directory, which for a test
    or a script started in the checkout is the checkout. A handler someone else installed is
    left as it is."""
    import sys

    import mujoco
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(
            lambda text: print(f'MuJoCo warning: {text}', file=sys.stderr, flush=True))


def build_mujoco_spec(scene='flat', scene_height=None, actuator_params=None, ground_friction=0.8,
                      timestep=0.001):
    """MjSpec of the robot in a scene.

    scene: 'flat'; 'platform' (the robot stands on a box of scene_height, default 0.4 m, whose
    back edge is just behind the heels, so a back flip lands on the ground behind it);
    'table' (a box of scene_height, default 0.25 m, in front of the toes).
    actuator_params: dict of (NUM_JOINTS,) arrays 'armature', 'damping', 'friction' (from
    humanoid_actuators); None leaves them zero.
    """
    import mujoco
    if scene not in SCENES:
        raise ValueError(f'unknown scene {scene!r}; scenes are {SCENES}')
    route_mujoco_warnings()
    spec = mujoco.MjSpec.from_file(urdf_path())
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.noslip_iterations = 0
    base = spec.body(BASE_LINK)
    base.add_freejoint(name='floating_base')

    for geom in spec.geoms:
        body_name = geom.parent.name if hasattr(geom, 'parent') else ''
        geom.contype, geom.conaffinity = _geom_collision_bits(body_name)
        geom.friction = [ground_friction, 0.02, 0.002]
        geom.condim = 3
        geom.solref = [CONTACT_TIME_CONSTANT_S, 1.0]

    _add_touch_sites(spec)
    _add_scene(spec, scene, scene_height, ground_friction)
    for index, name in enumerate(JOINT_NAMES):
        joint = spec.joint(name)
        if actuator_params is not None:
            joint.armature = float(actuator_params['armature'][index])
            joint.damping = float(actuator_params['damping'][index])
            joint.frictionloss = float(actuator_params['friction'][index])
        # Torque actuators without limits: the actuator model clips in the sim node.
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          ctrllimited=0, gear=[1, 0, 0, 0, 0, 0])
    return spec


def _geom_collision_bits(body_name):
    if body_name.startswith('left_') and _is_leg(body_name):
        return _LEFT_LEG_BIT, _WORLD_BIT | _RIGHT_LEG_BIT
    if body_name.startswith('right_') and _is_leg(body_name):
        return _RIGHT_LEG_BIT, _WORLD_BIT | _LEFT_LEG_BIT
    return _BODY_BIT, _WORLD_BIT


def _is_leg(body_name):
    return any(part in body_name for part in ('upper_leg', 'lower_leg', 'foot'))


def _add_touch_sites(spec):
    import mujoco
    offsets = _contact_offsets()
    for name in CONTACT_NAMES:
        foot = spec.body(f'{name.split("_")[0]}_foot')
        length = 0.08 if name.endswith('toe') else 0.06
        centre = offsets[name] + np.array([0.0, 0.0, 0.01])
        half = np.array([length / 2, 0.02, 0.01]) + _TOUCH_MARGIN
        foot.add_site(name=f'{name}_touch', pos=centre, size=half,
                      type=mujoco.mjtGeom.mjGEOM_BOX)
        foot.add_site(name=f'{name}_point', pos=offsets[name], size=[0.005, 0, 0])
        spec.add_sensor(name=f'{name}_touch', type=mujoco.mjtSensor.mjSENS_TOUCH,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f'{name}_touch')


def _add_scene(spec, scene, scene_height, ground_friction):
    import mujoco
    world = spec.worldbody
    friction = [ground_friction, 0.02, 0.002]
    world.add_geom(name='ground', type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 0.1],
                   contype=_WORLD_BIT, conaffinity=_LEFT_LEG_BIT | _RIGHT_LEG_BIT | _BODY_BIT,
                   friction=friction, solref=[CONTACT_TIME_CONSTANT_S, 1.0],
                   rgba=[0.55, 0.6, 0.65, 1])
    height = scene_surface_height(scene, scene_height)
    if scene == 'platform':
        world.add_geom(name='platform', type=mujoco.mjtGeom.mjGEOM_BOX,
                       pos=[platform_back_edge() + 0.5, 0, height / 2], size=[0.5, 0.6, height / 2],
                       contype=_WORLD_BIT,
                       conaffinity=_LEFT_LEG_BIT | _RIGHT_LEG_BIT | _BODY_BIT,
                       friction=friction, solref=[CONTACT_TIME_CONSTANT_S, 1.0],
                       rgba=[0.45, 0.35, 0.3, 1])
    elif scene == 'table':
        edge = table_front_edge()
        world.add_geom(name='table', type=mujoco.mjtGeom.mjGEOM_BOX,
                       pos=[edge + 0.4, 0, height / 2], size=[0.4, 0.6, height / 2],
                       contype=_WORLD_BIT,
                       conaffinity=_LEFT_LEG_BIT | _RIGHT_LEG_BIT | _BODY_BIT,
                       friction=friction, solref=[CONTACT_TIME_CONSTANT_S, 1.0],
                       rgba=[0.45, 0.35, 0.3, 1])
    world.add_light(pos=[0, -1, 3], dir=[0, 0.3, -1], diffuse=[0.8, 0.8, 0.8])


def scene_surface_height(scene, scene_height=None):
    """Height of the box of a scene (0 for flat), with the scene defaults."""
    defaults = {'flat': 0.0, 'platform': 0.4, 'table': 0.25}
    if scene not in defaults:
        raise ValueError(f'unknown scene {scene!r}; scenes are {SCENES}')
    if scene == 'flat':
        return 0.0
    height = defaults[scene] if not scene_height else float(scene_height)
    if not 0.05 <= height <= 0.6:
        raise ValueError(f'{scene} height {height} m outside [0.05, 0.6] m')
    return height


def platform_back_edge():
    """x of the platform's back edge (m): 0.12 m behind the base origin at start (the heels
    are at -0.05 m), so that a back flip off it clears it."""
    return -0.12


def table_front_edge():
    """x of the table's front edge (m): 0.25 m ahead of the base origin at start."""
    return 0.25


def start_surface_height(scene, scene_height=None):
    """Height of the surface the robot starts on."""
    return scene_surface_height(scene, scene_height) if scene == 'platform' else 0.0


def link_collision_cylinder(link_name):
    """(centre (3,) in the link frame, unit axis (3,) in it, radius, length) of the URDF's
    cylinder collision of a link (ValueError if it has none)."""
    import xml.etree.ElementTree as ElementTree

    import pinocchio as pin
    root = ElementTree.parse(urdf_path()).getroot()
    for link in root.iter('link'):
        if link.get('name') != link_name:
            continue
        for collision in link.iter('collision'):
            cylinder = collision.find('geometry/cylinder')
            if cylinder is None:
                continue
            origin = collision.find('origin')
            xyz = np.zeros(3) if origin is None else np.array(
                [float(v) for v in origin.get('xyz', '0 0 0').split()])
            rpy = np.zeros(3) if origin is None else np.array(
                [float(v) for v in origin.get('rpy', '0 0 0').split()])
            # URDF cylinders lie along their origin frame's z.
            axis = pin.rpy.rpyToMatrix(*rpy)[:, 2]
            return xyz, axis, float(cylinder.get('radius')), float(cylinder.get('length'))
    raise ValueError(f'link {link_name!r} has no cylinder collision in {urdf_path()}')


def foot_link_names():
    return FOOT_LINKS
