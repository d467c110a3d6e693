"""The task interface of the WBIC (in the style of Cheetah-Software's WBC ``Task``).

A task is an operational-space quantity x(q) with

* ``jacobian`` J (dim x nv), ẋ = J q̇;
* ``drift`` J̇ q̇ (dim), so ẍ = J q̈ + J̇ q̇;
* the command: ``position_error`` e (for the Δq recursion), ``velocity_desired`` ẋ^des (for the
  q̇ recursion) and ``acceleration_command`` ẍ^cmd = ẍ^des + K_p e + K_d (ẋ^des − ẋ) (for the q̈
  recursion).

Each concrete task overrides the three hooks ``_update_jacobian``, ``_update_drift`` and
``_update_command``; ``update(dyn)`` calls them in that order on a fresh ``RobotDynamics``.
References are set with ``set_reference`` before ``update``.
"""
import numpy as np


def _gain(value, dim, name):
    # The broadcast of np.broadcast_to(value, (dim,)).copy(), by assignment into a fresh
    # array: a fifth of its cost (the gains are set on every tick).
    value = np.asarray(value, dtype=float)
    if value.ndim > 1:
        raise ValueError(f'{name} must be a scalar or a {dim}-vector, not {value.shape}')
    gain = np.empty(dim)
    gain[...] = value
    if not (np.isfinite(gain).all() and (gain >= 0.0).all()):
        raise ValueError(f'{name} must be finite and >= 0, not {value}')
    return gain


class Task:
    """Base class of a WBIC task; see the module docstring."""

    name = 'task'

    def __init__(self, dim, kp=0.0, kd=0.0):
        if dim <= 0:
            raise ValueError(f'task dimension must be > 0, not {dim}')
        self.dim = int(dim)
        self.kp = _gain(kp, self.dim, f'{self.name} kp')
        self.kd = _gain(kd, self.dim, f'{self.name} kd')
        self.jacobian = None
        self.drift = np.zeros(self.dim)
        self.position_error = np.zeros(self.dim)
        self.velocity_desired = np.zeros(self.dim)
        self.acceleration_command = np.zeros(self.dim)

    def set_gains(self, kp=None, kd=None):
        """Replace the task-space PD gains (scalars or dim-vectors, >= 0)."""
        if kp is not None:
            self.kp = _gain(kp, self.dim, f'{self.name} kp')
        if kd is not None:
            self.kd = _gain(kd, self.dim, f'{self.name} kd')

    def update(self, dyn):
        """Fill jacobian, drift and the command at the state held by dyn (RobotDynamics)."""
        self._update_jacobian(dyn)
        self._update_drift(dyn)
        self._update_command(dyn)
        if self.jacobian.shape != (self.dim, dyn.nv):
            raise RuntimeError(f'{self.name}: Jacobian shape {self.jacobian.shape}')

    def _update_jacobian(self, dyn):
        raise NotImplementedError

    def _update_drift(self, dyn):
        raise NotImplementedError

    def _update_command(self, dyn):
        raise NotImplementedError

    @staticmethod
    def _reference(value, dim, name):
        out = np.asarray(value, dtype=float).ravel()
        if out.shape != (dim,):
            raise ValueError(f'{name} must have {dim} entries, not {out.shape}')
        if not np.isfinite(out).all():
            raise ValueError(f'{name} has a non-finite entry')
        return out.copy()
