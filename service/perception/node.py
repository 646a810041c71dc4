"""The perception coroutine: the wrist camera's cable cloud at camera rate, the head camera's
socket pose at ``socket_rate_hz``.

Each frame's numeric work runs in a worker thread (``asyncio.to_thread``), so the event loop (and
the 100 Hz control loop on it) is never held by perception. Nothing raises out of :meth:`run`
for bad data or a failing camera: a DriverError, a bad frame or an internal error becomes a
not-found message with the reason, logged at a limited rate and counted, and the loop goes on.
The caller (``service.app``) opens the cameras and declares the node's liveliness token.
"""

from __future__ import annotations

import asyncio
import logging
from collections import Counter
from dataclasses import replace
from typing import Any

import numpy as np

from drivers.protocol import RGBDCamera, RGBDFrame
from schemas.messages import ArmState, CableCloud, SocketPose
from service.bus.ratelog import RateLimitedLog
from service.clock import Clock, Rate
from service.perception import skeleton
from service.perception.cable_cloud import CableEstimate, extract_cable_cloud
from service.perception.cable_instances import LIGHT, Candidate
from service.perception.camera_geometry import frame_problem
from service.perception.config import CableConfig, PerceptionConfig
from service.perception.detectors import CableDetector, make_detector
from service.perception.messages import cloud_message, socket_message
from service.perception.polarity import may_be_cable, paint_out
from service.perception.self_filter import SelfFilter, behind_the_jaws
from service.perception.socket_pose import SocketEstimate, estimate_socket_pose

log = logging.getLogger("cableplug.perception")

ARM_STATE_MAX_SKEW_NS = 100_000_000  # the self-filter uses an arm state within 0.1 s of the frame
RETRY_S = 0.1  # service-clock pause after a camera failure before the next read
#: While holding: the stretch of cable the model describes lies this far in front of the jaws
#: along the end effector's x (towards the plug) [m]: past the fingers, up to beyond the longest
#: grasp distance plus the plug (0.30 m + 0.05 m of the power profile).
HELD_AHEAD_M = (0.02, 0.45)


class PerceptionNode:
    """Publishes ``perception/cable_cloud`` (every wrist frame) and ``perception/socket``.

    ``counters``: frames, found and not-found per stage, camera errors, internal errors.
    ``detector``: default from ``cfg.detector`` (setup raises DetectorError for a bad model).
    """

    def __init__(
        self,
        cfg: PerceptionConfig,
        bus,
        clock: Clock,
        wrist: RGBDCamera,
        head: RGBDCamera,
        detector: CableDetector | None = None,
    ) -> None:
        self.cfg, self.bus, self.clock = cfg, bus, clock
        self.wrist, self.head = wrist, head
        self.detector = detector if detector is not None else make_detector(cfg.detector)
        self.counters: Counter[str] = Counter()
        self._log = RateLimitedLog(log, cfg.log_interval_s)
        self._cloud_pub = bus.publisher("perception/cable_cloud", CableCloud)
        self._socket_pub = bus.publisher("perception/socket", SocketPose)
        self.self_filter = SelfFilter()
        # where the target socket was last found (world): settles "two empty sockets" later on
        self.socket_prior_m: np.ndarray | None = None
        self._arm = None  # latest `arm/state` reader, declared in run() (needs the event loop)
        self._frame_pubs: dict[str, Any] = {}  # camera name -> `camera/{name}/frame`
        # the last chosen cable in the image: the next frame's choice prefers continuity
        self.cable_prior: Candidate | None = None
        # whether the last cable found was lighter than its background (a white cable)
        self.cable_light = False

    def publish_frames(self, cameras: list[str]) -> None:
        """Publish every input frame of these cameras (``wrist``, ``head``) on
        `camera/{name}/frame` (`[record] camera_frames`: a recording can feed perception again).
        On demand: Zenoh carries a frame only while another process subscribes (`cableplug
        record`); the service's own recorder takes it in the process, the same bytes."""
        from schemas.messages import CameraFrame

        for name in cameras:
            key = f"camera/{name}/frame"
            self._frame_pubs[name] = self.bus.publisher(key, CameraFrame, on_demand=True)

    def _publish_frame(self, name: str, frame: RGBDFrame) -> None:
        """In the worker thread: encoding ~2 MB must not hold the event loop."""
        pub = self._frame_pubs.get(name)
        if pub is None or frame_problem(frame):
            return
        from drivers.bus_camera import frame_message

        try:
            pub.put(frame_message(name, frame))
        except Exception as e:  # a debug stream never stops perception
            self._log.warning(f"{name}-frame", f"{name} frame not published: {e}")

    def arm_state_at(self, frame: RGBDFrame) -> ArmState | None:
        """The latest `arm/state` when it is within ARM_STATE_MAX_SKEW_NS of the frame."""
        state = self._arm.get() if self._arm is not None else None
        if state is None or abs(frame.stamp_ns - state.header.stamp_ns) > ARM_STATE_MAX_SKEW_NS:
            return None
        return state

    def arm_mask_frame(self, frame: RGBDFrame, state: ArmState | None = None) -> RGBDFrame:
        """The frame with the arm's own pixels (robot self-filter, from the measured joints on
        `arm/state`, or ``state``) painted white and their depth removed, so that the arm's dark
        links and fingers are never taken for the cable (:func:`mask_arm`). Unchanged when no
        fresh arm state is known."""
        state = state or self.arm_state_at(frame)
        if state is None or frame_problem(frame):  # extract_cable_cloud reports a bad frame
            return frame
        self.counters["self_filtered_frames"] += 1
        return mask_arm(
            frame,
            self.self_filter,
            state.position_rad,
            state.gripper.closed,
            state.T_world_ee.matrix() if state.gripper.holding else None,
            self.cfg.cable.dark_max_gray,
            self.cable_light,
        )

    async def run(self) -> None:
        """Both stages until cancelled."""
        if self._arm is None:
            self._arm = self.bus.latest("arm/state", ArmState)
        await asyncio.to_thread(skeleton.warm_up)  # compiled or cached kernels, off the loop
        await asyncio.gather(self._cable_loop(), self._socket_loop())

    # -- per-frame steps (run in a worker thread; never raise) ---------------------------------

    def cable_step(self, frame: RGBDFrame) -> CableCloud:
        """One wrist frame -> its CableCloud message (found or not, with the reason)."""
        self._publish_frame("wrist", frame)
        try:
            state = self.arm_state_at(frame)
            held = state is not None and state.gripper.holding
            est = extract_cable_cloud(
                self.arm_mask_frame(frame, state),
                self.detector,
                self.cfg.cable,
                self.cable_prior,
                state.T_world_ee.matrix() if held and state is not None else None,
            )
            self.cable_prior = est.cable_2d
            if (
                self.cable_prior is not None
                and (self.cable_prior.polarity == LIGHT) != self.cable_light
            ):
                self.cable_light = not self.cable_light
                shade = "lighter" if self.cable_light else "darker"
                log.info(f"the cable is {shade} than its background")
            if held:
                held_est = held_cloud(est, self.cfg.cable)
                self.counters["held_without_plug"] += held_est is not est
                est = held_est
        except Exception as e:  # a bug must not stop the stream; report it as not-found
            self.counters["cable_internal_errors"] += 1
            est = CableEstimate(found=False, reason=f"internal error: {type(e).__name__}: {e}")
        return cloud_message(est, _stamp(frame, self.clock))

    def socket_step(self, frame: RGBDFrame) -> SocketPose:
        """One head frame -> its SocketPose message (found or not, with the reason)."""
        self._publish_frame("head", frame)
        try:
            est = estimate_socket_pose(frame, self.cfg.socket, prior_m=self.socket_prior_m)
        except Exception as e:
            self.counters["socket_internal_errors"] += 1
            est = SocketEstimate(found=False, reason=f"internal error: {type(e).__name__}: {e}")
        msg = socket_message(est, _stamp(frame, self.clock))
        if msg.found and msg.pose is not None:
            self.socket_prior_m = np.array(msg.pose.position_m)
        return msg

    # -- loops ---------------------------------------------------------------------------------

    async def _cable_loop(self) -> None:
        while True:
            frame = await self._read(self.wrist, "wrist")
            if frame is None:
                lost = CableEstimate(found=False, reason=self._last_camera_error)
                self._publish_cloud(cloud_message(lost, self.clock.now_ns()))
                await self.clock.sleep(RETRY_S)
                continue
            self._publish_cloud(await asyncio.to_thread(self.cable_step, frame))

    async def _socket_loop(self) -> None:
        rate = Rate(self.clock, self.cfg.socket_rate_hz)
        while True:
            await rate.tick()
            frame = await self._read(self.head, "head")
            if frame is None:
                lost = SocketEstimate(found=False, reason=self._last_camera_error)
                self._publish_socket(socket_message(lost, self.clock.now_ns()))
                continue
            self._publish_socket(await asyncio.to_thread(self.socket_step, frame))

    _last_camera_error = ""

    async def _read(self, camera: RGBDCamera, which: str) -> RGBDFrame | None:
        """The camera's next frame, or None (the reason in ``_last_camera_error``)."""
        try:
            return await camera.next_frame()
        except asyncio.CancelledError:
            raise
        except Exception as e:  # DriverError, or a driver's bug: both are a camera failure here
            self.counters[f"{which}_camera_errors"] += 1
            self._last_camera_error = f"{which} camera: {type(e).__name__}: {e}"
            self._log.warning(f"{which}-camera", self._last_camera_error)
            return None

    def _publish_cloud(self, msg: CableCloud) -> None:
        self._count("cable", msg.found, msg.reason)
        self._cloud_pub.put(msg)

    def _publish_socket(self, msg: SocketPose) -> None:
        self._count("socket", msg.found, msg.reason)
        self._socket_pub.put(msg)

    def _count(self, stage: str, found: bool, reason: str) -> None:
        self.counters[f"{stage}_frames"] += 1
        self.counters[f"{stage}_{'found' if found else 'not_found'}"] += 1
        if not found:
            self._log.warning(f"{stage}:{reason.split(':')[0]}", f"{stage} not found: {reason}")


def mask_arm(
    frame: RGBDFrame,
    self_filter: SelfFilter,
    q_rad: np.ndarray,
    closed: bool | None,
    T_world_ee_held: np.ndarray | None,
    dark_max_gray: int,
    light: bool = False,
) -> RGBDFrame:
    """``frame`` (a valid one) with the arm's pixels painted out (white; for a ``light`` cable
    the local background, ``polarity.paint_out``) and their depth removed: the self-filter's
    silhouette refined with the depth of the pixels that may be the cable (dark ones; light
    thin structures for a light cable: only they can be taken for it); while holding
    (``T_world_ee_held``, the end effector's pose), also those pixels off the held stretch
    (``behind_the_jaws``, ``HELD_AHEAD_M``)."""
    dark = may_be_cable(frame.color, dark_max_gray, light)
    k, T = frame.intrinsics, frame.T_world_camera
    mask = self_filter.mask(q_rad, k, T, closed=closed, depth_m=frame.depth_m, test=dark)
    if T_world_ee_held is not None:
        # the arm's pixels are neither dark nor ranged once painted: test the others only
        mask |= behind_the_jaws(dark & ~mask, frame.depth_m, k, T, T_world_ee_held, HELD_AHEAD_M)
    color, depth = paint_out(frame.color, mask, light), frame.depth_m.copy()
    depth[mask] = 0.0
    return replace(frame, color=color, depth_m=depth)


def held_cloud(est: CableEstimate, cfg: CableConfig) -> CableEstimate:
    """The estimate of a frame taken while the gripper holds the cable: not found when its
    plug was not identified. Held, the plug hangs in front of the jaws in the camera's view and
    the held stretch's cloud must end in it; a cloud without it ends elsewhere, and the plug's
    points kept as cable put the model's tip a plug length or more beyond the true tip, and the
    alignment would servo on that tip."""
    if not est.found or est.plug is not None or not cfg.remove_plug or est.points_m is None:
        return est
    return replace(
        est,
        found=False,
        points_m=None,
        reason=(
            f"holding the cable, but no plug identified at the end of its {len(est.points_m)} "
            "points (the held plug must be in view)"
        ),
    )


def _stamp(frame: RGBDFrame, clock: Clock) -> int:
    """The frame's capture stamp when it is a valid one, else now."""
    s = getattr(frame, "stamp_ns", None)
    return int(s) if isinstance(s, int) and s >= 0 else clock.now_ns()
