"""Plans kept on disk between planner processes, keyed by everything a plan depends on.

Every ``scripts/run_motion.sh`` starts a new planner node, which used to build the NLP
(~50-90 s on the 2-core machine for a flip) and solve it (~10 s) again for a request it had
answered in the run before. A robotics engineer changing a WBIC gain and running the motion
again gets the same plan (IPOPT from the same start is deterministic), so it is read back.

The key is a SHA-256 over: the resolved request (``MotionTask``: the motion library entry
with its parameters), the mode, the planner settings and weights, the actuator and battery
models, and the source of the packages a plan is computed from (humanoid_planner,
humanoid_description with its URDF, humanoid_actuators). Any change there is a miss; nothing
is ever invalidated by hand. Entries are pickles written atomically (a temporary file, then a
rename), so a killed planner never leaves a torn entry; an unreadable entry is a miss.
Only successful plans are stored. The cache is local to one clone (``scripts/start.sh`` puts
it in ``build/plan_cache``); pickles are only read from there.
"""
import hashlib
import os
import pickle
import tempfile

# The packages whose code decides a plan (the kinematics, the limits, the NLP), and the URDF.
_SOURCE_PACKAGES = ('humanoid_planner', 'humanoid_description', 'humanoid_actuators')


def source_fingerprint():
    """SHA-256 hex of the Python sources of the packages a plan is computed from and of the
    robot's URDF."""
    import importlib

    from humanoid_description.model import urdf_path
    paths = []
    for name in _SOURCE_PACKAGES:
        root = os.path.dirname(importlib.import_module(name).__file__)
        paths += sorted(os.path.join(root, f) for f in os.listdir(root) if f.endswith('.py'))
    paths.append(urdf_path())
    return files_digest(paths).hexdigest()


def files_digest(paths):
    """hashlib SHA-256 object over the files' names and contents, in the order given."""
    digest = hashlib.sha256()
    for path in paths:
        digest.update(os.path.basename(path).encode())
        with open(path, 'rb') as stream:
            digest.update(stream.read())
    return digest


def state_digest(*objects):
    """SHA-256 hex of the numbers held by model objects (arrays, scalars, strings, nested
    objects and mappings), for the key: the actuator and battery models are not picklable."""
    import numpy as np
    digest = hashlib.sha256()

    def feed(value, depth=0):
        if depth > 8:
            raise ValueError('model objects nested too deep for the plan cache key')
        if isinstance(value, np.ndarray):
            digest.update(f'{value.dtype}{value.shape}'.encode())
            digest.update(np.ascontiguousarray(value).tobytes())
        elif value is None or isinstance(value, (bool, int, float, str, bytes)):
            digest.update(repr(value).encode())
        elif isinstance(value, (tuple, list)):
            digest.update(b'[')
            for item in value:
                feed(item, depth + 1)
            digest.update(b']')
        elif hasattr(value, 'items'):
            for name, item in sorted(value.items(), key=lambda pair: str(pair[0])):
                digest.update(str(name).encode())
                feed(item, depth + 1)
        elif hasattr(value, '__dict__') or hasattr(value, '__slots__'):
            digest.update(type(value).__qualname__.encode())
            fields = getattr(value, '__dict__', None) or {
                name: getattr(value, name) for name in value.__slots__}
            feed(fields, depth + 1)
        else:
            raise ValueError(f'cannot key the plan cache on a {type(value).__name__}')
    for obj in objects:
        feed(obj)
    return digest.hexdigest()


class PlanCache:
    """A folder of pickled plans. ``directory``: created on first store."""

    def __init__(self, directory, fingerprint=None):
        if not directory:
            raise ValueError('plan cache directory is empty')
        self.directory = os.path.abspath(os.path.expanduser(directory))
        self.fingerprint = fingerprint if fingerprint is not None else source_fingerprint()
        self.last_error = ''

    def key(self, *parts):
        """Entry name of a request: parts are reprs of what the plan depends on."""
        digest = hashlib.sha256(self.fingerprint.encode())
        for part in parts:
            digest.update(b'\0' + part.encode())
        return digest.hexdigest()[:32]

    def _path(self, key):
        return os.path.join(self.directory, f'{key}.pkl')

    def load(self, key):
        """The stored plan of key, or None (no entry, or one that cannot be read)."""
        path = self._path(key)
        if not os.path.exists(path):
            return None
        try:
            with open(path, 'rb') as stream:
                return pickle.load(stream)
        except Exception as error:  # noqa: BLE001 - a bad entry is a miss, never a failure
            self.last_error = f'unreadable plan cache entry {path}: {error}'
            return None

    def store(self, key, plan):
        """Write plan under key atomically; False (and last_error) if it could not be."""
        try:
            os.makedirs(self.directory, exist_ok=True)
            handle, temporary = tempfile.mkstemp(dir=self.directory, suffix='.tmp')
            with os.fdopen(handle, 'wb') as stream:
                pickle.dump(plan, stream, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(temporary, self._path(key))
            return True
        except OSError as error:
            self.last_error = f'plan cache not written ({self.directory}): {error}'
            return False
