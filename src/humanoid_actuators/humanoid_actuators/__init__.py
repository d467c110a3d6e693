"""Motor, gear and battery model of the MIT Humanoid, eq. (1)-(5): a plain library (no ROS).

* ``ActuatorModel``: torque interval of the 16 joints from joint speed and bus voltage (motor
  eq. (1)-(3), U10 saturation, current and gearbox limits, belt stages), clipping, friction and
  the planner's linear torque-speed approximation. See ``motor.py``.
* ``Battery``: eq. (4) power and eq. (5) bus droop with the 50 % floor. See ``battery.py``.
* ``load_default_model()`` / ``load_default_battery()``: both from config/actuators.yaml as
  installed to this package's share/ (or $HUMANOID_CONFIG_DIR): ``default_config_path()``.
"""

from .battery import Battery, BusState
from .config import ActuatorConfig, default_config_path, parse_config, read_config_file
from .motor import ActuatorModel, LinearTorqueSpeedLimits

__all__ = [
    'ActuatorConfig',
    'ActuatorModel',
    'Battery',
    'BusState',
    'LinearTorqueSpeedLimits',
    'default_config_path',
    'load_default_battery',
    'load_default_model',
    'parse_config',
    'read_config_file',
]


def load_default_model():
    """ActuatorModel built from the default config/actuators.yaml (see default_config_path)."""
    return ActuatorModel.from_yaml(default_config_path())


def load_default_battery():
    """Battery built from the default config/actuators.yaml (see default_config_path)."""
    return Battery.from_yaml(default_config_path())
