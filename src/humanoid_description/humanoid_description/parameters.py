"""A node's ROS parameters from its config/<file>.yaml: declared with descriptors, checked on set.

The yaml file (``<node>: ros__parameters:``) is the one source of every default: a node lists
for each parameter only what the file cannot say (a ``Spec``: description, range, length,
choices, read-only), and ``ParameterSet`` declares the file's values with a
ParameterDescriptor each (description, FloatingPointRange / IntegerRange, read_only).

Every change (``ros2 param set``, a params file, a --ros-args override) goes through one
on-set callback that checks the whole change before anything is taken: the type (as declared),
finite numbers, the range, an array's length, a string's choices, then the node's own
``derive(values)`` on the merged values (cross-parameter checks and the derived state, e.g. the
WBIC's ControllerConfig, built from the new values). One bad value refuses the whole change
and nothing is kept of it; only after every check passed is ``apply(derived)`` called, so
derived state is only ever rebuilt from good values.

No ROS import at module level (the checks are unit-tested without a graph).
"""
import array
import math
import os
from dataclasses import dataclass
from pathlib import Path

CONFIG_DIR_ENV_VAR = 'HUMANOID_CONFIG_DIR'
# The parameter every node has from rclpy itself; it is in most files, never in a Spec.
ROS_OWN = ('use_sim_time',)


@dataclass(frozen=True)
class Spec:
    """What a yaml value cannot say about its parameter.

    low / high: inclusive bounds of a number or of every entry of a number array; open_low:
    the bound low is excluded (> low). length: exact entries of an array (None: any, at least
    min_length). choices: allowed strings (of a string or of each entry of a string array).
    read_only: read at start only (a later set is refused, with that reason). kind: the value
    type when the yaml's own cannot tell ('float' for a number written 1, 'str[]' for []).
    """

    description: str
    low: float = None
    high: float = None
    open_low: bool = False
    length: int = None
    min_length: int = 0
    choices: tuple = None
    read_only: bool = False
    kind: str = None


KINDS = ('bool', 'int', 'float', 'str', 'bool[]', 'int[]', 'float[]', 'str[]')


def config_path(file_name):
    """Path of a config/ file as its package installed it: share/<package>/config/<file_name>
    (setup.py data_files), found through the ament index among the humanoid_* packages.

    $HUMANOID_CONFIG_DIR, when set, is the folder to read instead (a test's own copy).
    :raises FileNotFoundError: naming where it looked (no build yet: run scripts/setup.sh).
    """
    env_dir = os.environ.get(CONFIG_DIR_ENV_VAR)
    if env_dir:
        candidate = Path(env_dir) / file_name
        if not candidate.is_file():
            raise FileNotFoundError(f'${CONFIG_DIR_ENV_VAR} is {env_dir!r} but {candidate} '
                                    'does not exist')
        return candidate
    from ament_index_python.packages import get_packages_with_prefixes
    found = [Path(prefix) / 'share' / package / 'config' / file_name
             for package, prefix in sorted(get_packages_with_prefixes().items())
             if package.startswith('humanoid_')]
    found = [path for path in found if path.is_file()]
    if len(found) > 1:
        raise FileNotFoundError(f'config {file_name} is installed by more than one package: '
                                f'{", ".join(map(str, found))}')
    if not found:
        raise FileNotFoundError(f'no humanoid_* package on AMENT_PREFIX_PATH installs config '
                                f'{file_name} (build with scripts/setup.sh, source '
                                f'scripts/env.sh, or set ${CONFIG_DIR_ENV_VAR})')
    return found[0]


def flatten(tree, prefix=''):
    """Flat dotted {name: value} of a nested mapping (ROS's view of a params file)."""
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, dict):
            flat.update(flatten(value, name))
        else:
            flat[name] = value
    return flat


def yaml_parameters(file_name, node_name):
    """The flat {name: value} of ``node_name: ros__parameters:`` in config/<file_name>,
    without rclpy's own parameters (use_sim_time)."""
    import yaml
    path = config_path(file_name) if not os.path.isabs(str(file_name)) else Path(file_name)
    with open(path, encoding='utf-8') as stream:
        document = yaml.safe_load(stream)
    try:
        tree = document[node_name]['ros__parameters']
    except (KeyError, TypeError):
        raise ValueError(f'{path}: no {node_name}/ros__parameters section') from None
    return {k: v for k, v in flatten(tree).items() if k not in ROS_OWN}


def kind_of(value, spec=None):
    """The parameter kind of a yaml value (the spec's kind wins)."""
    if spec is not None and spec.kind:
        return spec.kind
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'int'
    if isinstance(value, float):
        return 'float'
    if isinstance(value, str):
        return 'str'
    if isinstance(value, (list, tuple)):
        if not value:
            raise ValueError('an empty list needs a Spec kind')
        inner = {kind_of(v) for v in value}
        if inner == {'int', 'float'}:
            inner = {'float'}
        if len(inner) != 1:
            raise ValueError(f'mixed list {value!r}')
        return inner.pop() + '[]'
    raise ValueError(f'no parameter kind for {value!r}')


def coerce_default(value, kind):
    """A yaml value as its declared kind (1 -> 1.0 for a float, a tuple as a list)."""
    if kind == 'float':
        return float(value)
    if kind == 'float[]':
        return [float(v) for v in value]
    if kind.endswith('[]'):
        return list(value)
    return value


def as_list(value):
    """A ROS array value (list, tuple or array.array) as a list; anything else unchanged."""
    if isinstance(value, (list, tuple, array.array)):
        return list(value)
    return value


def normalise(value, kind):
    """A value as the checks see it: arrays as lists; for an array kind, an unset value or an
    empty byte array (how ROS reads ``[]``) is the empty list."""
    if kind.endswith('[]') and (value is None or (isinstance(value, bytes) and not value)):
        return []
    return as_list(value)


def _is_number(value, kind):
    if isinstance(value, bool):
        return False
    if kind == 'int':
        return isinstance(value, int)
    return isinstance(value, (int, float))


def check_value(name, value, spec, kind):
    """'' if value is a good value of the parameter, else the reason (naming it)."""
    base = kind[:-2] if kind.endswith('[]') else kind
    if kind.endswith('[]'):
        if not isinstance(value, (list, tuple, array.array)):
            return f'{name} must be a list of {base}, not {value!r}'
        entries = list(value)
        if spec.length is not None and len(entries) != spec.length:
            return f'{name} must have {spec.length} entries, not {len(entries)}'
        if len(entries) < spec.min_length:
            return f'{name} must have at least {spec.min_length} entries, not {len(entries)}'
    else:
        entries = [value]
    for entry in entries:
        if base == 'bool':
            if not isinstance(entry, bool):
                return f'{name} must be a boolean, not {entry!r}'
        elif base == 'str':
            if not isinstance(entry, str):
                return f'{name} must be a string, not {entry!r}'
            if spec.choices is not None and entry not in spec.choices:
                return f'{name} must be one of {list(spec.choices)}, not {entry!r}'
        else:
            if not _is_number(entry, base):
                return f'{name} must be {"an integer" if base == "int" else "a number"}, ' \
                       f'not {entry!r}'
            if not math.isfinite(entry):
                return f'{name} must be finite, not {entry!r}'
            if spec.low is not None and (entry <= spec.low if spec.open_low
                                         else entry < spec.low):
                return f'{name} must be {">" if spec.open_low else ">="} {spec.low}, ' \
                       f'not {entry!r}'
            if spec.high is not None and entry > spec.high:
                return f'{name} must be <= {spec.high}, not {entry!r}'
    return ''


def range_text(spec):
    if spec.low is None and spec.high is None:
        return ''
    low = '' if spec.low is None else f'{spec.low} {"<" if spec.open_low else "<="} '
    high = '' if spec.high is None else f' <= {spec.high}'
    return f'{low}value{high}'


class ParameterCheck:
    """The checks of one node's parameters, without ROS: specs + the yaml's defaults.

    defaults: {name: yaml value}; specs: {name: Spec} (every default needs one, and every spec
    a default: a parameter without a file value, or a file value without a description, is an
    error at start). derive(values) -> derived state, or raises ValueError / TypeError naming
    the bad parameter.
    """

    def __init__(self, defaults, specs, derive=None):
        missing = sorted(set(defaults) - set(specs))
        extra = sorted(set(specs) - set(defaults))
        if missing or extra:
            raise ValueError(f'parameters without a Spec: {missing}; Specs without a value in '
                             f'the file: {extra}')
        self.specs = dict(specs)
        self.kinds = {name: kind_of(defaults[name], specs[name]) for name in defaults}
        self.defaults = {name: coerce_default(value, self.kinds[name])
                         for name, value in defaults.items()}
        for name, value in self.defaults.items():
            reason = check_value(name, value, self.specs[name], self.kinds[name])
            if reason:
                raise ValueError(f'the file value is bad: {reason}')
        self.derive = derive
        self.values = dict(self.defaults)

    def check(self, changes, current=None, started=True):
        """(merged values, derived, '') for a good change {name: value}, else (None, None,
        reason). Nothing is kept: the caller takes the result on success."""
        values = dict(self.values if current is None else current)
        for name, value in changes.items():
            if name in ROS_OWN:
                continue
            if name not in self.specs:
                return None, None, f'unknown parameter {name}'
            spec = self.specs[name]
            if started and spec.read_only:
                return None, None, f'{name} is read at start only (restart the node to change it)'
            value = normalise(value, self.kinds[name])
            reason = check_value(name, value, spec, self.kinds[name])
            if reason:
                return None, None, reason
            values[name] = value
        derived = None
        if self.derive is not None:
            try:
                derived = self.derive(values)
            except (ValueError, TypeError, KeyError) as error:
                return None, None, str(error)
        return values, derived, ''

    def descriptor(self, name):
        """The rcl_interfaces ParameterDescriptor of a parameter."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
        spec, kind = self.specs[name], self.kinds[name]
        text = spec.description
        extra = [range_text(spec)] if range_text(spec) else []
        if spec.length is not None:
            extra.append(f'{spec.length} entries')
        if spec.choices is not None:
            extra.append(f'one of {list(spec.choices)}')
        if spec.read_only:
            extra.append('read at start only')
        if extra:
            text = f'{text} ({"; ".join(extra)})'
        descriptor = ParameterDescriptor(description=text, read_only=spec.read_only)
        if kind == 'float' and spec.low is not None and spec.high is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
        if kind == 'int' and spec.low is not None and spec.high is not None:
            descriptor.integer_range = [IntegerRange(from_value=int(math.ceil(spec.low)),
                                                     to_value=int(spec.high), step=1)]
        # An empty default list has no ROS type of its own: the checks above hold its type.
        if kind.endswith('[]') and not self.defaults[name]:
            descriptor.dynamic_typing = True
        return descriptor


class ParameterSet(ParameterCheck):
    """Declares a node's parameters from a yaml file and keeps them checked.

    node: the rclpy Node. file_name, node_name: the yaml and its section (node_name: the
    node's name). apply(derived, values, changed): called after a good change (not at the
    declaration), to rebuild what depends on the values.

    After construction, ``values`` holds the declared values (the file's, or the overrides
    given at start) and ``derived`` what derive made of them.
    """

    def __init__(self, node, file_name, specs, derive=None, apply=None, node_name=None):
        super().__init__(yaml_parameters(file_name, node_name or node.get_name()), specs,
                         derive)
        self.node = node
        self.apply = apply
        self._declaring = True
        self.derived = None
        node.add_on_set_parameters_callback(self._on_set)
        for name, default in self.defaults.items():
            node.declare_parameter(name, default, self.descriptor(name))
        self._declaring = False
        self.values = {name: normalise(node.get_parameter(name).value, self.kinds[name])
                       for name in self.defaults}
        values, derived, reason = self.check({}, self.values, started=False)
        if reason:
            raise ValueError(f'{node.get_name()}: {reason}')
        self.derived = derived

    def __getitem__(self, name):
        return self.values[name]

    def _on_set(self, parameters):
        from rcl_interfaces.msg import SetParametersResult
        changes = {p.name: as_list(p.value) for p in parameters if p.name in self.specs}
        if self._declaring:
            # One parameter at a time while they are declared (the others not yet there):
            # its own checks only; derive runs on all of them once they are.
            for name, value in changes.items():
                reason = check_value(name, normalise(value, self.kinds[name]),
                                     self.specs[name], self.kinds[name])
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
            return SetParametersResult(successful=True)
        values, derived, reason = self.check(changes)
        if reason:
            self.node.get_logger().warn(f'parameter change refused: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        if self.apply is not None:
            try:
                self.apply(derived, values, set(changes))
            except (ValueError, TypeError) as error:
                return SetParametersResult(successful=False, reason=str(error))
        self.values, self.derived = values, derived
        return SetParametersResult(successful=True)
