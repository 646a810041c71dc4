"""Bus messages (pydantic v2) and their msgpack codec."""

from schemas.base import Array, Header, Message, Pose
from schemas.messages import *  # noqa: F403
from schemas.messages import ALL_MESSAGES

__all__ = ["Array", "Header", "Message", "Pose", "ALL_MESSAGES"]
