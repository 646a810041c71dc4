"""The Kinova JACO v2's SDK driver (``JacoArm``); its kinematic model is ``service.kinematics``."""

from drivers.jaco.arm import JacoArm

__all__ = ["JacoArm"]
