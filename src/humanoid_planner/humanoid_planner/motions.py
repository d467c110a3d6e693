"""The motion selector's library: motions, their parameters, schedules and terminal sets (no ROS).

``MotionLibrary.from_yaml(config/motions.yaml)`` validates the file once; ``library.task(name,
parameter_names, parameter_values)`` checks a request (unknown motion, unknown or repeated
parameter, lengths that differ, NaN, a value out of its documented range: ValueError with a
message that says what is wrong) and returns a ``MotionTask``: everything the reference builder
and the optimiser need, with the contact schedule fixed in advance.
"""

import math
from dataclasses import dataclass, field

import yaml
from humanoid_description.model import (SCENES, platform_back_edge, scene_surface_height,
                                         table_front_edge)
from humanoid_description.parameters import config_path
from humanoid_planner.kinematics import SEQUENCES

MOTIONS_FILE = 'motions.yaml'
SETTABLE = ('rotation', 'flight_duration', 'distance_x', 'distance_y', 'scene_height')
# The WBIC's flight corrections a motion may ask for (config/motions.yaml flight_corrections,
# carried in the plan; their gains are the WBIC's, config/wbic.yaml flight.*):
#   turn_sync: the legs follow the plan at the time it has turned as far as the body
#   touchdown_timing: the plan time advanced or delayed by the predicted impact capture point
#   landing_hip_offset: the hip pitches offset by the predicted impact capture point
FLIGHT_CORRECTIONS = ('turn_sync', 'touchdown_timing', 'landing_hip_offset')
_MOTION_KEYS = ('scene', 'sequence', 'stance_duration', 'flight_duration', 'rotation',
                'displacement', 'displacement_tolerance', 'liftoff_rotation_fraction',
                'crouch_flexion', 'liftoff_flexion', 'tuck_flexion', 'landing_flexion',
                'parameters')
_OPTIONAL_MOTION_KEYS = ('stance_rotation_range', 'sagittal_symmetry', 'min_touchdown_knee_height',
                         'torque_margin', 'min_contact_force', 'friction_coefficient', 'dt',
                         'capture_time_scale', 'capture_point_along_turn', 'landing_turn',
                         'max_touchdown_foot_speed',
                         'max_touchdown_turn_rate', 'min_touchdown_shoulder_pitch',
                         'max_touchdown_shoulder_abad',
                         'min_flight_knee_separation', 'min_flight_foot_separation',
                         'arm_edge_clearance', 'flight_corrections')
_TERMINAL_KEYS = ('rotation_tolerance', 'secondary_angle_tolerance', 'capture_point_over_feet',
                  'capture_time_scale', 'min_touchdown_com_height',
                  'edge_margin')


def default_motions_path():
    """config/motions.yaml as installed to this package's share/ (or in $HUMANOID_CONFIG_DIR
    when set): humanoid_description.parameters.config_path."""
    return config_path(MOTIONS_FILE)


@dataclass(frozen=True)
class ParameterSpec:
    """One request parameter of a motion and its documented range."""

    name: str
    default: float
    minimum: float
    maximum: float
    unit: str
    sets: str
    doc: str = ''


@dataclass(frozen=True)
class MotionSpec:
    """One motion of motions.yaml (validated)."""

    name: str
    scene: str
    sequence: str
    stance_duration: float
    flight_duration: float
    rotation: float
    displacement: tuple
    displacement_tolerance: tuple
    liftoff_rotation_fraction: float
    crouch_flexion: float
    liftoff_flexion: float
    tuck_flexion: float
    landing_flexion: float
    parameters: dict
    # rad, bounds of the main angle over the stance knots (optional; see motions.yaml)
    stance_rotation_range: tuple = (-math.inf, math.inf)
    sagittal_symmetry: bool = False  # left joints = right joints, no roll, yaw or sideways
    # m, lowest knee above the landing surface at touchdown (optional; see motions.yaml)
    min_touchdown_knee_height: float = 0.0
    torque_margin: float = None  # optional: the AAKD margin of this motion (planner default)
    min_contact_force: float = None  # optional: N, its stance f_z floor (planner default)
    friction_coefficient: float = None  # optional: its friction pyramid's mu (planner default)
    dt: float = None                 # optional: s, its knot spacing (the file's dt otherwise)
    capture_time_scale: float = None  # optional: its terminal capture-time share
    # m (optional): the touchdown capture point's place from the feet's centre along the turn's
    # direction of travel (a flip's; negative: short of the turn)
    capture_point_along_turn: float = None
    # rad (optional): the turn its landing makes after touchdown; the plan touches down this
    # much short of the rotation
    landing_turn: float = 0.0
    # m/s (optional): the contact points' speed relative to the CoM in the flight's last knots
    max_touchdown_foot_speed: float = None
    max_touchdown_turn_rate: float = None  # rad/s (optional): the main angle's at touchdown
    # rad (optional): lowest shoulder pitch at touchdown (negative raises the arms forward)
    min_touchdown_shoulder_pitch: float = None
    # rad (optional): highest shoulder ab/ad at touchdown (positive spreads the arms)
    max_touchdown_shoulder_abad: float = None
    min_flight_knee_separation: float = None
    min_flight_foot_separation: float = None
    # m (optional): the forearms' least distance from the scene's box in flight
    arm_edge_clearance: float = None
    flight_corrections: tuple = ()  # optional: names of FLIGHT_CORRECTIONS the WBIC applies


@dataclass(frozen=True)
class MotionTask:
    """A resolved request: schedule, terminal set and the values the reference needs.

    Knots k = 0..n_knots-1 at t_k = k dt. Knot 0 is the standing start at rest; knots
    0..n_stance are in stance (all four contacts fixed), knots n_stance+1..n_knots-1 in flight;
    the last knot is the touchdown, where the terminal set holds. Lift-off is at
    t = n_stance dt, touchdown at (n_knots - 1) dt.
    """

    motion: str
    scene: str
    scene_height: float
    start_surface: float
    landing_surface: float
    sequence: str
    dt: float
    n_stance: int
    n_flight: int
    rotation: float  # rad, the main angle at touchdown (the motion's, less its landing turn)
    displacement: tuple
    displacement_tolerance: tuple
    rotation_tolerance: float
    secondary_angle_tolerance: float
    capture_point_over_feet: float
    capture_time_scale: float
    # (2,) m: where the touchdown capture point sits from the feet's centre, world x y (the
    # motion's capture_point_along_turn along its turn's direction of travel)
    capture_point_target: tuple
    liftoff_rotation_fraction: float
    min_touchdown_com_height: float  # m above the landing surface
    flexion: dict
    box_edge: float = 0.0          # x of the box edge the flight must clear (0 if none)
    box_height: float = 0.0        # height of that box (0: flat ground everywhere)
    landing_x_min: float = -math.inf
    landing_x_max: float = math.inf
    parameters: dict = field(default_factory=dict)
    stance_rotation_range: tuple = (-math.inf, math.inf)
    sagittal_symmetry: bool = False  # left joints = right joints, no roll, yaw or sideways
    min_touchdown_knee_height: float = 0.0  # m above the landing surface (0: unbounded)
    torque_margin: float = None  # the motion's AAKD margin; None: the planner's setting
    min_contact_force: float = None  # N, the motion's stance f_z floor; None: the planner's
    friction_coefficient: float = None  # the motion's pyramid mu; None: the planner's
    max_touchdown_foot_speed: float = None  # m/s, feet relative to the CoM; None: unbounded
    max_touchdown_turn_rate: float = None   # rad/s, main angle rate at touchdown; None: free
    min_touchdown_shoulder_pitch: float = None  # rad, shoulders at touchdown; None: free
    max_touchdown_shoulder_abad: float = None   # rad, shoulders at touchdown; None: free
    min_flight_knee_separation: float = None  # m, knees apart (base y) in flight; None: free
    # m, toes and heels apart (base y) in flight; None: the planner's min_flight_foot_separation
    min_flight_foot_separation: float = None
    # m, the forearms' least distance from the scene's box in flight; None: unbounded
    arm_edge_clearance: float = None
    # rad, signed as the rotation: the turn the landing makes after touchdown (rotation is
    # short of the motion's by this much); the landing ends in the touchdown's orientation
    # turned on by it about the main axis
    landing_turn: float = 0.0
    # the WBIC's flight corrections this motion uses (names of FLIGHT_CORRECTIONS), carried in
    # the plan: the controllers read them there, not by the motion's name
    flight_corrections: tuple = ()
    # q (22,) of a measured standing start in the planner's frame (Planner.start_configuration);
    # None: the stand pose (reference.initial_configuration)
    start_configuration: tuple = None

    @property
    def n_knots(self):
        return self.n_stance + self.n_flight + 1

    @property
    def liftoff_time(self):
        return self.n_stance * self.dt

    @property
    def touchdown_time(self):
        return (self.n_knots - 1) * self.dt

    @property
    def main_axis(self):
        return self.sequence[0]

    def key(self):
        """Hashable identity of the request (cache key with the mode)."""
        return (self.motion, tuple(sorted(self.parameters.items())), self.start_configuration)


def _number(raw, key, where, low=-math.inf, high=math.inf):
    value = raw.get(key) if isinstance(raw, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{where}.{key} must be a number, got {value!r}')
    value = float(value)
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f'{where}.{key} = {value} outside [{low}, {high}]')
    return value


def _pair(raw, key, where):
    value = raw.get(key)
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)):
        raise ValueError(f'{where}.{key} must be a list of two finite numbers, got {value!r}')
    return (float(value[0]), float(value[1]))


def _range(raw, key, where):
    """Optional [low, high] (rad) with low < high; (-inf, inf) when absent."""
    if key not in raw:
        return (-math.inf, math.inf)
    low, high = _pair(raw, key, where)
    if not low < high:
        raise ValueError(f'{where}.{key} must be [low, high] with low < high, got {raw[key]}')
    return (low, high)


def main_axis_vector(sequence):
    """(x, y, z) unit vector of an orientation sequence's main (first) rotation axis."""
    return tuple(float(name == sequence[0]) for name in 'xyz')


def _capture_point_target(sequence, rotation, along_turn):
    """(x, y) m: along_turn (m) along the direction a rotation about the sequence's main axis
    carries the body over its feet, axis x up (a pitch about +y travels +x, a roll about +x
    travels -y); (0, 0) for a turn about the vertical or no turn."""
    turn = along_turn * math.copysign(1.0, rotation) if rotation else 0.0
    axis_x, axis_y, _ = main_axis_vector(sequence)
    return (turn * axis_y, -turn * axis_x)


def _optional_number(raw, key, where, low, high, default=None):
    """Optional number in [low, high]; default when absent."""
    return _number(raw, key, where, low, high) if key in raw else default


def _flag(raw, key, where):
    """Optional boolean, False when absent."""
    value = raw.get(key, False)
    if not isinstance(value, bool):
        raise ValueError(f'{where}.{key} must be true or false, got {value!r}')
    return value


def _corrections(raw, key, where):
    """Optional list of FLIGHT_CORRECTIONS names without repeats, () when absent."""
    value = raw.get(key, [])
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise ValueError(f'{where}.{key} must be a list of names, got {value!r}')
    unknown = [v for v in value if v not in FLIGHT_CORRECTIONS]
    if unknown or len(set(value)) != len(value):
        raise ValueError(f'{where}.{key}: {list(value)} must name each of '
                         f'{FLIGHT_CORRECTIONS} at most once')
    return tuple(value)


def _parse_parameter(name, raw, where):
    if not isinstance(raw, dict):
        raise ValueError(f'{where} must be a mapping')
    sets = raw.get('sets')
    if sets not in SETTABLE:
        raise ValueError(f'{where}.sets must be one of {SETTABLE}, got {sets!r}')
    low = _number(raw, 'min', where)
    high = _number(raw, 'max', where)
    default = _number(raw, 'default', where, low, high)
    return ParameterSpec(name=name, default=default, minimum=low, maximum=high,
                         unit=str(raw.get('unit', '')), sets=sets, doc=str(raw.get('doc', '')))


def _parse_motion(name, raw):
    where = f'motions.{name}'
    if not isinstance(raw, dict):
        raise ValueError(f'{where} must be a mapping')
    missing = [k for k in _MOTION_KEYS if k not in raw]
    unknown = [k for k in raw if k not in _MOTION_KEYS + _OPTIONAL_MOTION_KEYS]
    if missing or unknown:
        raise ValueError(f'{where}: missing keys {missing}, unknown keys {unknown}')
    if raw['scene'] not in SCENES:
        raise ValueError(f'{where}.scene must be one of {SCENES}')
    if raw['sequence'] not in SEQUENCES:
        raise ValueError(f'{where}.sequence must be one of {SEQUENCES}')
    params = raw['parameters'] or {}
    if not isinstance(params, dict):
        raise ValueError(f'{where}.parameters must be a mapping')
    return MotionSpec(
        name=name, scene=raw['scene'], sequence=raw['sequence'],
        stance_duration=_number(raw, 'stance_duration', where, 0.1, 1.5),
        flight_duration=_number(raw, 'flight_duration', where, 0.1, 1.5),
        rotation=_number(raw, 'rotation', where, -7.0, 7.0),
        displacement=_pair(raw, 'displacement', where),
        displacement_tolerance=_pair(raw, 'displacement_tolerance', where),
        liftoff_rotation_fraction=_number(raw, 'liftoff_rotation_fraction', where, 0.0, 0.5),
        crouch_flexion=_number(raw, 'crouch_flexion', where, 0.1, 1.5),
        liftoff_flexion=_number(raw, 'liftoff_flexion', where, 0.05, 1.5),
        tuck_flexion=_number(raw, 'tuck_flexion', where, 0.1, 1.5),
        landing_flexion=_number(raw, 'landing_flexion', where, 0.1, 1.5),
        parameters={p: _parse_parameter(p, spec, f'{where}.parameters.{p}')
                    for p, spec in params.items()},
        stance_rotation_range=_range(raw, 'stance_rotation_range', where),
        sagittal_symmetry=_flag(raw, 'sagittal_symmetry', where),
        min_touchdown_knee_height=_optional_number(raw, 'min_touchdown_knee_height', where,
                                                   0.0, 0.5, 0.0),
        torque_margin=_optional_number(raw, 'torque_margin', where, 0.3, 1.0),
        min_contact_force=_optional_number(raw, 'min_contact_force', where, 0.0, 100.0),
        friction_coefficient=_optional_number(raw, 'friction_coefficient', where, 0.1, 1.5),
        dt=_optional_number(raw, 'dt', where, 0.005, 0.1),
        capture_time_scale=_optional_number(raw, 'capture_time_scale', where, 0.0, 1.0),
        capture_point_along_turn=_optional_number(raw, 'capture_point_along_turn', where,
                                                  -0.2, 0.2),
        landing_turn=_optional_number(raw, 'landing_turn', where, 0.0, 0.5, 0.0),
        max_touchdown_foot_speed=_optional_number(raw, 'max_touchdown_foot_speed', where,
                                                  0.1, 20.0),
        max_touchdown_turn_rate=_optional_number(raw, 'max_touchdown_turn_rate', where,
                                                 0.1, 30.0),
        min_touchdown_shoulder_pitch=_optional_number(raw, 'min_touchdown_shoulder_pitch',
                                                      where, -3.0, 0.0),
        max_touchdown_shoulder_abad=_optional_number(raw, 'max_touchdown_shoulder_abad',
                                                     where, 0.0, 2.6),
        min_flight_knee_separation=_optional_number(raw, 'min_flight_knee_separation', where,
                                                    0.0, 0.3),
        min_flight_foot_separation=_optional_number(raw, 'min_flight_foot_separation', where,
                                                    0.0, 0.3),
        arm_edge_clearance=_optional_number(raw, 'arm_edge_clearance', where, 0.0, 0.2),
        flight_corrections=_corrections(raw, 'flight_corrections', where),
    )


class MotionLibrary:
    """The validated motion library of motions.yaml."""

    def __init__(self, raw):
        if not isinstance(raw, dict) or 'motions' not in raw:
            raise ValueError('motions file must be a mapping with a motions: section')
        self.dt = _number(raw, 'dt', 'config', 0.005, 0.1)
        terminal = raw.get('terminal', {})
        self.terminal = {k: _number(terminal, k, 'terminal', 0.0, 1.0) for k in _TERMINAL_KEYS}
        self.terminal['capture_point_along_turn'] = _number(
            terminal, 'capture_point_along_turn', 'terminal', -0.2, 0.2)
        self.motions = {str(n): _parse_motion(str(n), m) for n, m in raw['motions'].items()}

    @classmethod
    def from_yaml(cls, path=None):
        """Library from a motions.yaml (default: default_motions_path())."""
        with open(path or default_motions_path(), encoding='utf-8') as stream:
            return cls(yaml.safe_load(stream))

    def names(self):
        return tuple(self.motions)

    def spec(self, name):
        if name not in self.motions:
            raise ValueError(f'unknown motion {name!r}; motions are {", ".join(self.motions)}')
        return self.motions[name]

    def check_parameters(self, name, parameter_names=(), parameter_values=()):
        """Validated {parameter: value} with defaults filled in; ValueError says what is wrong."""
        spec = self.spec(name)
        names = list(parameter_names)
        values = list(parameter_values)
        if len(names) != len(values):
            raise ValueError(f'parameter_names has {len(names)} entries but parameter_values has '
                             f'{len(values)}; they must have the same length')
        resolved = {p.name: p.default for p in spec.parameters.values()}
        seen = set()
        for pname, value in zip(names, values):
            if pname not in spec.parameters:
                known = ', '.join(spec.parameters) or 'none'
                raise ValueError(f'motion {name!r} has no parameter {pname!r} (parameters: '
                                 f'{known})')
            if pname in seen:
                raise ValueError(f'parameter {pname!r} given twice')
            seen.add(pname)
            pspec = spec.parameters[pname]
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f'parameter {pname!r} is {value}, not a finite number')
            if not pspec.minimum <= value <= pspec.maximum:
                raise ValueError(f'parameter {pname!r} = {value:g} {pspec.unit} outside its '
                                 f'range [{pspec.minimum:g}, {pspec.maximum:g}] {pspec.unit}')
            resolved[pname] = value
        return resolved

    def task(self, name, parameter_names=(), parameter_values=()):
        """MotionTask of a request (ValueError for a request that cannot be served)."""
        spec = self.spec(name)
        params = self.check_parameters(name, parameter_names, parameter_values)
        values = {'rotation': spec.rotation, 'flight_duration': spec.flight_duration,
                  'distance_x': spec.displacement[0], 'distance_y': spec.displacement[1],
                  'scene_height': None}
        for pname, value in params.items():
            values[spec.parameters[pname].sets] = value
        if spec.landing_turn and not spec.landing_turn < abs(values['rotation']):
            raise ValueError(f'motion {name!r}: landing_turn {spec.landing_turn:g} rad must be '
                             f'under its rotation, |{values["rotation"]:g}| rad')
        height = scene_surface_height(spec.scene, values['scene_height'])
        dt = self.dt if spec.dt is None else spec.dt
        n_stance = max(2, int(round(spec.stance_duration / dt)))
        n_flight = max(2, int(round(values['flight_duration'] / dt)))
        margin = self.terminal['edge_margin']
        extra = {}
        start_surface, landing_surface = 0.0, 0.0
        if spec.scene == 'platform':
            start_surface = height
            extra = dict(box_edge=platform_back_edge(), box_height=height,
                         landing_x_max=platform_back_edge() - margin)
        elif spec.scene == 'table':
            landing_surface = height
            extra = dict(box_edge=table_front_edge(), box_height=height,
                         landing_x_min=table_front_edge() + margin)
        return MotionTask(
            motion=name, scene=spec.scene, scene_height=height if spec.scene != 'flat' else 0.0,
            start_surface=start_surface, landing_surface=landing_surface,
            sequence=spec.sequence, dt=dt, n_stance=n_stance, n_flight=n_flight,
            rotation=values['rotation'] - math.copysign(spec.landing_turn, values['rotation']),
            displacement=(values['distance_x'], values['distance_y']),
            displacement_tolerance=spec.displacement_tolerance,
            rotation_tolerance=self.terminal['rotation_tolerance'],
            secondary_angle_tolerance=self.terminal['secondary_angle_tolerance'],
            capture_point_over_feet=self.terminal['capture_point_over_feet'],
            capture_time_scale=(self.terminal['capture_time_scale']
                                if spec.capture_time_scale is None else spec.capture_time_scale),
            capture_point_target=_capture_point_target(
                spec.sequence, values['rotation'],
                (self.terminal['capture_point_along_turn'] if spec.capture_point_along_turn is None
                 else spec.capture_point_along_turn)),
            min_touchdown_com_height=self.terminal['min_touchdown_com_height'],
            liftoff_rotation_fraction=spec.liftoff_rotation_fraction,
            flexion={'crouch': spec.crouch_flexion, 'liftoff': spec.liftoff_flexion,
                     'tuck': spec.tuck_flexion, 'landing': spec.landing_flexion},
            parameters=params, stance_rotation_range=spec.stance_rotation_range,
            sagittal_symmetry=spec.sagittal_symmetry,
            min_touchdown_knee_height=spec.min_touchdown_knee_height,
            torque_margin=spec.torque_margin, min_contact_force=spec.min_contact_force,
            friction_coefficient=spec.friction_coefficient,
            max_touchdown_foot_speed=spec.max_touchdown_foot_speed,
            max_touchdown_turn_rate=spec.max_touchdown_turn_rate,
            min_touchdown_shoulder_pitch=spec.min_touchdown_shoulder_pitch,
            max_touchdown_shoulder_abad=spec.max_touchdown_shoulder_abad,
            min_flight_knee_separation=spec.min_flight_knee_separation,
            min_flight_foot_separation=spec.min_flight_foot_separation,
            arm_edge_clearance=spec.arm_edge_clearance if spec.scene != 'flat' else None,
            landing_turn=math.copysign(spec.landing_turn, values['rotation']),
            flight_corrections=spec.flight_corrections,
            **extra)
