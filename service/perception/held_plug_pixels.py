"""While the gripper holds the cable: the held plug's pixels beyond the detector's corridor.

The detector finds a cable by its local contrast, which only structures narrower than its
structuring element have (``cable_instances``: a little wider than the widest cable, 4 % of the
short side). Held in front of a camera on the hand, the plug is close: the power plug, 16 mm
across at 0.2-0.3 m, is 30-50 px wide, wider than that, and the skeleton stops at the plug's back;
the corridor around the skeleton then holds the cable and not the plug, and no plug is found.

Rule (the plug continues the held stretch at its far end, as dark as the cable):

1. the far end: the chosen skeleton's point farthest in the image from the jaws' centre
   (projected; the held stretch leaves the jaws and ends in the plug);
2. the reach: ``PLUG_REACH_LENGTHS`` plug lengths at the depth seen around that end
   (f L / Z pixels; the candidate's depth when none is seen there);
3. the plug's pixels: those within the reach of the end on the cable's side of the candidate's
   level in its channel (``CableChoice.told_apart``), connected (8-neighbours) to the corridor's
   pixels. They are added to the detection's mask and box; what is not the plug among them is
   left to the later steps: the depth-edge cut, the held stretch's attachment in space
   (``held_stretch``) and the thickness rule (``cable_plug``).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from drivers.protocol import RGBDFrame
from service.perception.cable_instances import DARK, Candidate
from service.perception.detectors.protocol import Detection

PLUG_REACH_LENGTHS = 1.5
END_WINDOW_PX = 4  # the depth around the far end: the median of a 9 x 9 window's returns
MAX_REACH_PX = 240  # half the short side of a VGA image: a plug nearer than that is not held


def far_end_uv(cand: Candidate, frame: RGBDFrame, T_world_jaws: np.ndarray) -> np.ndarray | None:
    """(u, v) of the skeleton point farthest from the jaws' centre in the image (rule 1); None
    when the jaws' centre is behind the camera."""
    T = np.asarray(frame.T_world_camera, dtype=np.float64)
    pc = (np.asarray(T_world_jaws, dtype=np.float64)[:3, 3] - T[:3, 3]) @ T[:3, :3]
    if pc[2] <= 0 or len(cand.points_uv) == 0:
        return None
    k = frame.intrinsics
    jaws = np.array([k.fx * pc[0] / pc[2] + k.cx, k.fy * pc[1] / pc[2] + k.cy])
    d2 = ((cand.points_uv - jaws) ** 2).sum(axis=1)
    return cand.points_uv[int(np.argmax(d2))]


def reach_px(frame: RGBDFrame, end_uv: np.ndarray, cand: Candidate, plug_length_m: float) -> int:
    """Rule 2: how far from the end the plug's pixels may be [px]; 0 when no depth is known."""
    h, w = frame.depth_m.shape
    u, v = int(round(end_uv[0])), int(round(end_uv[1]))
    r = END_WINDOW_PX
    patch = frame.depth_m[max(v - r, 0) : v + r + 1, max(u - r, 0) : u + r + 1]
    z = patch[(patch > 0) & np.isfinite(patch)]
    z_m = float(np.median(z)) if len(z) else (cand.depth_m or 0.0)
    if not z_m > 0:
        return 0
    reach = np.ceil(PLUG_REACH_LENGTHS * plug_length_m * frame.intrinsics.fx / z_m)
    return int(min(reach, MAX_REACH_PX))


def with_plug_pixels(
    frame: RGBDFrame,
    cand: Candidate,
    det: Detection,
    T_world_jaws: np.ndarray,
    plug_length_m: float,
) -> Detection:
    """``det`` (the candidate's detection, with its mask) with the held plug's pixels added
    (module docstring); unchanged without a mask, a far end or a reach."""
    if det.mask is None or plug_length_m <= 0:
        return det
    end = far_end_uv(cand, frame, T_world_jaws)
    reach = 0 if end is None else reach_px(frame, end, cand, plug_length_m)
    if reach <= 0 or end is None:
        return det
    h, w = frame.depth_m.shape
    b0 = [int(x) for x in det.box_uv]
    eu, ev = int(round(end[0])), int(round(end[1]))
    u0, v0 = max(min(b0[0], eu - reach), 0), max(min(b0[1], ev - reach), 0)
    u1, v1 = min(max(b0[2], eu + reach + 1), w), min(max(b0[3], ev + reach + 1), h)
    chan = frame.color[v0:v1, u0:u1, cand.channel]
    # OpenCV's stubs take no scalar for the second operand; it accepts one
    if cand.polarity == DARK:
        like = cv2.compare(chan, cand.level, cv2.CMP_LE)  # type: ignore[call-overload]
    else:
        like = cv2.compare(chan, cand.level, cv2.CMP_GE)  # type: ignore[call-overload]
    disc = np.zeros_like(like)
    cv2.circle(disc, (eu - u0, ev - v0), reach, 255, -1)
    base = np.zeros_like(like)
    base[b0[1] - v0 : b0[3] - v0, b0[0] - u0 : b0[2] - u0] = det.mask
    region = cv2.bitwise_or(cv2.bitwise_and(like, disc), base)
    n, labels = cv2.connectedComponents(region, connectivity=8)
    keep = np.zeros(n, bool)
    keep[np.unique(labels[base > 0])] = True
    keep[0] = False
    mask = np.where(keep[labels], 255, 0).astype(np.uint8)
    return replace(det, box_uv=(float(u0), float(v0), float(u1), float(v1)), mask=mask)
