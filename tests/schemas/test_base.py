"""Messages are immutable once built: by their constructor and by the codec's compiled path alike;
a changed message is a copy."""

from __future__ import annotations

import numpy as np
import pydantic
import pytest

from schemas.base import Header
from schemas.codec import decode, encode
from schemas.messages import CableCloud


def _cloud() -> CableCloud:
    return CableCloud(header=Header(stamp_ns=5), found=True, points_m=np.zeros((4, 3), np.float32))


def test_a_built_or_decoded_message_refuses_assignment_and_copies_with_changes() -> None:
    built = _cloud()
    decoded = decode(encode(built), CableCloud, "perception/cable_cloud")
    for msg in (built, decoded):
        with pytest.raises(pydantic.ValidationError, match="frozen"):
            msg.found = False
        with pytest.raises(pydantic.ValidationError, match="frozen"):
            msg.header.stamp_ns = 7
    changed = built.model_copy(update={"header": Header(stamp_ns=7)})
    assert changed.header.stamp_ns == 7 and built.header.stamp_ns == 5
