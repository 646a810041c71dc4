"""The Kinova JACO v2: its model (``model``) and its SDK driver (``JacoArm``)."""

from drivers.jaco.arm import JacoArm

__all__ = ["JacoArm"]
