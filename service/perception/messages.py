"""Estimates -> bus messages (``SocketPose``, ``CableCloud``), never raising: a value the schema
rejects (NaN, a non-unit quaternion) turns the message into not-found with the reason, so
nothing invalid-looking is ever published."""

from __future__ import annotations

import numpy as np
from pydantic import ValidationError

from schemas.base import Header, Pose
from schemas.messages import CableCloud, CircleCandidate, SocketPose
from service.perception.cable_cloud import CableEstimate
from service.perception.socket_pose import SocketEstimate

MAX_CANDIDATES = 8  # runners-up reported in a SocketPose


def _vec(v) -> tuple[float, float, float] | None:
    if v is None:
        return None
    x, y, z = (float(a) for a in np.asarray(v).reshape(3))
    return x, y, z


def _first_error(e: ValidationError) -> str:
    err = e.errors()[0]
    return f"{'.'.join(str(p) for p in err['loc'])}: {err['msg']}"


def socket_message(est: SocketEstimate, stamp_ns: int) -> SocketPose:
    """The SocketPose of an estimate (world frame)."""
    header = Header(stamp_ns=max(int(stamp_ns), 0), frame_id="world")
    cands = [
        CircleCandidate(pixel_uv=c.pixel_uv, radius_px=c.radius_px, score=c.score)
        for c in est.candidates[:MAX_CANDIDATES]
    ]
    if not est.found or est.T_world_socket is None:
        return SocketPose(
            header=header,
            found=False,
            reason=est.reason or "not found",
            inlier_ratio=est.inlier_ratio,
            candidates=cands,
        )
    try:
        return SocketPose(
            header=header,
            found=True,
            pose=Pose.from_matrix(est.T_world_socket),
            normal=_vec(est.normal),
            pixel_uv=est.pixel_uv,
            radius_px=est.radius_px,
            depth_m=est.depth_m,
            position_on_plane_m=_vec(est.position_on_plane_m),
            confidence=est.confidence,
            inlier_ratio=est.inlier_ratio,
            candidates=cands,
        )
    except ValidationError as e:
        return SocketPose(header=header, found=False, reason=f"invalid estimate: {_first_error(e)}")


def cloud_message(est: CableEstimate, stamp_ns: int) -> CableCloud:
    """The CableCloud of an estimate (world frame); not-found carries an empty (0, 3) cloud."""
    header = Header(stamp_ns=max(int(stamp_ns), 0), frame_id="world")
    empty = np.zeros((0, 3), np.float32)
    if not est.found:
        return CableCloud(
            header=header, found=False, reason=est.reason or "not found", points_m=empty
        )
    plug = est.plug
    try:
        return CableCloud(
            header=header,
            found=True,
            points_m=est.points_m,
            box_uv=est.box_uv,
            box_score=est.box_score,
            center_pixel_uv=est.center_pixel_uv,
            center_m=_vec(est.center_m),
            plug_tip_m=_vec(plug.tip_m) if plug else None,
            plug_direction=_vec(plug.direction) if plug else None,
        )
    except ValidationError as e:
        return CableCloud(
            header=header,
            found=False,
            reason=f"invalid estimate: {_first_error(e)}",
            points_m=empty,
        )
