"""Configuration of service/perception (the `[perception]` section and its subsections).

TOML layout::

    [perception]            socket_rate_hz, log_interval_s
    [perception.socket]     Hough, radius range, darkness, wall plane (paper III-A)
    [perception.cable]      dark mask, pass-through box, plug rule (paper III-B)
    [perception.detector]   which CableDetector: "classical" (default) or "yolo" + its ONNX file
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from service.config_base import Section


class SocketConfig(Section):
    """`[perception.socket]`: the target socket from the head camera (paper III-A).

    Hough (cv2.HoughCircles, HOUGH_GRADIENT): ``hough_dp`` inverse accumulator resolution,
    ``hough_canny_high`` the Canny upper threshold (param1), ``hough_accumulator`` the centre vote
    threshold (param2), ``hough_blur_px`` the median blur aperture before it (odd),
    ``max_hough_circles`` at most that many circles (and as many blobs) are scored;
    ``blob_candidates``: add round dark blobs as candidates (see ``socket_candidates``).
    Choice: the best-scoring plausible hole; when a second distinct one scores at least
    ``ambiguity_ratio`` of it, not found (ambiguous) unless one of them lies within
    ``prior_radius_m`` of where the target was found before (the node remembers it).
    Radius: hole radii outside [hole_radius_min_m, hole_radius_max_m] are rejected; the pixel
    range handed to Hough is derived from them with the wall's depth (r_px = f r_m / Z).
    Darkness: the mean gray level inside the circle must be below the ring's around it by at
    least ``min_contrast`` (0..1 of full scale).
    Depth plausibility: the rim (its points' median height above the wall) must stand between 0 and
    ``rim_max_height_m`` in front of the RANSAC wall plane (a socket's face may stand proud of the
    wall), give or take ``plane_tolerance_m``, and the inside must not stand out of the rim by
    more than ``protrusion_max_m`` (that rejects the plug seated in the source socket).
    Wall plane: RANSAC (Open3D ``segment_plane``) on the valid depth pixels sampled every
    ``plane_stride_px`` within [depth_min_m, depth_max_m], its hypotheses drawn from at most
    ``plane_ransac_points`` of them (every k-th) and judged on all; a plane whose normal is tilted
    more than
    ``wall_max_tilt_deg`` from horizontal (in world) is not the wall and the next plane is tried.
    When no plane holds ``plane_min_inlier_ratio`` of the view (a room with furniture), each
    candidate hole is scored against the plane fitted to a window ``local_window_m`` wide
    around it (``wall_plane.local_wall_plane``).
    """

    hough_dp: float = Field(default=1.0, ge=1.0, le=4.0)
    hough_canny_high: float = Field(default=100.0, gt=0.0)
    hough_accumulator: float = Field(default=10.0, gt=0.0)
    hough_blur_px: int = Field(default=3, ge=1, le=15)
    max_hough_circles: int = Field(default=30, ge=1)
    blob_candidates: bool = True
    hole_radius_min_m: float = Field(default=0.004, gt=0.0)
    hole_radius_max_m: float = Field(default=0.016, gt=0.0)
    min_contrast: float = Field(default=0.15, gt=0.0, le=1.0)
    rim_inner_ratio: float = Field(default=1.3, gt=1.0)
    rim_outer_ratio: float = Field(default=1.9, gt=1.0)
    rim_min_valid_fraction: float = Field(default=0.3, gt=0.0, le=1.0)
    plane_tolerance_m: float = Field(default=0.008, gt=0.0)
    rim_max_height_m: float = Field(default=0.03, ge=0.0)
    protrusion_max_m: float = Field(default=0.015, gt=0.0)
    ambiguity_ratio: float = Field(default=0.85, gt=0.0, le=1.0)
    prior_radius_m: float = Field(default=0.03, gt=0.0)
    depth_min_m: float = Field(default=0.3, ge=0.0)
    depth_max_m: float = Field(default=4.0, gt=0.0)
    plane_stride_px: int = Field(default=6, ge=1, le=64)
    plane_distance_m: float = Field(default=0.012, gt=0.0)
    plane_iterations: int = Field(default=300, ge=10)
    plane_min_points: int = Field(default=200, ge=3)
    plane_ransac_points: int = Field(default=1500, ge=3)
    plane_min_inlier_ratio: float = Field(default=0.3, gt=0.0, le=1.0)
    wall_max_tilt_deg: float = Field(default=30.0, gt=0.0, le=90.0)
    plane_seed: int = 0
    local_window_m: float = Field(default=0.15, gt=0.0, le=2.0)

    @model_validator(mode="after")
    def _ranges(self) -> SocketConfig:
        if self.hole_radius_min_m >= self.hole_radius_max_m:
            raise ValueError(
                f"hole_radius_min_m ({self.hole_radius_min_m}) must be < hole_radius_max_m "
                f"({self.hole_radius_max_m})"
            )
        if self.rim_inner_ratio >= self.rim_outer_ratio:
            raise ValueError("rim_inner_ratio must be < rim_outer_ratio")
        if self.depth_min_m >= self.depth_max_m:
            raise ValueError("depth_min_m must be < depth_max_m")
        if self.hough_blur_px % 2 == 0:
            raise ValueError(f"hough_blur_px must be odd, got {self.hough_blur_px}")
        return self


class CableConfig(Section):
    """`[perception.cable]`: the cable's point cloud from the wrist camera (paper III-B).

    Dark pixels: gray level <= ``dark_max_gray`` (0..255; 24 separates the simulator's black
    cable, <= 22, from its dark grey arm, >= 26: calibrate for real lighting), in connected
    components at least ``min_component_fraction`` of the largest, with a depth in
    [depth_min_m, depth_max_m], cut where the depth jumps by more than ``depth_jump_m`` between
    neighbours (``cable_pixels``). Pass-through: an axis-aligned box in ``world`` centred on the
    center pixel's point, half sizes ``passthrough_half_m`` (x, y, z). Plug rule (``cable_plug``):
    the cable's end nearest the wall (smallest world y) is the plug when it is at least
    ``plug_width_ratio`` times thicker than the cable behind it; its length is measured from the
    thickness profile around the nominal ``plug_length_m`` (0.05: the power profile's plug).
    ``max_points``: a larger cloud is thinned by a uniform stride. ``axis_offset_m``: the
    cable's radius; the camera sees the cable's surface, so each point is moved that far along
    its viewing ray onto the cable's axis (0 turns it off; 0.004: the power cord).
    ``plug_nose_radius_m``: the plug's round front beyond the point it seats with (the tip); when
    the nose is seen free (not inside a socket) its silhouette reaches R sin θ beyond the tip and
    is removed (``cable_plug``; 0: a flat-faced plug). 0.008: the simulator's plugs are capsules,
    the power plug's nose 9 mm, the HDMI face plate's 10 mm, and the 2nd-furthest point the
    estimator takes lies a little short of the silhouette (checked on held scenes of seeds
    20-24, not the benchmark's 0-9: along-axis error -0.6 mm power, -1.0 mm HDMI, mean).
    Calibrate for a real plug (its front beyond the face that seats).
    ``recess_margin_m``: a dark piece whose surroundings are nearer than it by more than this
    (median along its outline) is a recess, e.g. a socket's hole, and is not cable
    (``cable_pixels``; None turns the test off). 0.002: around the simulator's holes the
    median is -6 to -12 mm (seeds 0-5, the plug 1-10 cm in front of the target socket),
    around the cable >= +13 mm, and lying on the wall it would still be about +radius.
    """

    dark_max_gray: int = Field(default=24, ge=0, le=255)
    min_component_fraction: float = Field(default=0.1, ge=0.0, le=1.0)
    depth_jump_m: float = Field(default=0.015, gt=0.0)
    depth_min_m: float = Field(default=0.1, ge=0.0)
    depth_max_m: float = Field(default=2.0, gt=0.0)
    passthrough_half_m: tuple[float, float, float] = (0.35, 0.45, 0.35)
    min_points: int = Field(default=50, ge=3)
    max_points: int = Field(default=6000, ge=10)
    remove_plug: bool = True
    plug_length_m: float = Field(default=0.05, ge=0.0)
    plug_width_ratio: float = Field(default=1.5, ge=0.0)
    axis_offset_m: float = Field(default=0.004, ge=0.0, le=0.05)
    plug_nose_radius_m: float = Field(default=0.008, ge=0.0, le=0.05)
    recess_margin_m: float | None = Field(default=0.002, ge=0.0)

    @model_validator(mode="after")
    def _ranges(self) -> CableConfig:
        if self.depth_min_m >= self.depth_max_m:
            raise ValueError("depth_min_m must be < depth_max_m")
        if any(h <= 0 for h in self.passthrough_half_m):
            raise ValueError(f"passthrough_half_m must be > 0, got {self.passthrough_half_m}")
        return self


class DetectorConfig(Section):
    """`[perception.detector]`: the cable detector (the paper trained YOLO; the default needs no
    training data).

    classical (``cable_instances``): local contrast (black-hat and top-hat per colour channel) on
    an image area-averaged to about ``analysis_px`` on its short side, thresholds set per image
    (Otsu, a robust MAD rule, at least ``min_contrast`` of full scale), skeleton branches linked
    across junctions when one continues the other within ``link_max_deg``; a candidate is a
    cable when it is at most ``max_width_frac`` of the short side wide, at least
    ``min_length_frac`` of it long (with depth: ``min_length_m`` at its depth instead, a plug
    and some cable: a held stretch is short in the view), ``min_elongation`` times longer than
    wide and bends by at most ``max_turn_deg`` between chords two widths long. With depth: at least
    ``min_depth_fraction`` of it has a return, within [depth_min_m, depth_max_m] (the
    workspace), and its width matches a cable of ``cable_diameter_m`` at that depth (between
    half and twice f d / Z, give or take the pixel blur). With the previous frame's cable (the
    node's prior) only the region around it, grown by ``roi_margin_frac`` of the short side (the
    motion allowed between frames) and the closing's reach, is analysed first; the whole image
    when the cable is not found there or comes near the region's side. Relative sizes, not
    pixels: the same rule on a 640x480 wrist frame and on a 12 MP photo.
    yolo: ``model_path`` to an ONNX export (YOLOv5 or YOLOv8 layout, ``layout`` "auto" guesses
    from the output's shape), square ``input_size_px``, ``conf`` score threshold, ``iou`` NMS
    threshold, ``class_id`` the cable's class (None: any class).
    """

    kind: Literal["classical", "yolo"] = "classical"
    analysis_px: int = Field(default=240, ge=32, le=4096)
    min_contrast: float = Field(default=0.08, gt=0.0, le=1.0)
    max_width_frac: float = Field(default=0.04, gt=0.0, le=0.5)
    min_length_frac: float = Field(default=0.2, gt=0.0, le=4.0)
    min_length_m: float = Field(default=0.08, gt=0.0)
    min_elongation: float = Field(default=10.0, ge=1.0)
    max_turn_deg: float = Field(default=60.0, gt=0.0, le=180.0)
    link_max_deg: float = Field(default=45.0, gt=0.0, le=90.0)
    roi_margin_frac: float = Field(default=0.05, ge=0.0, le=1.0)
    cable_diameter_m: float = Field(default=0.008, gt=0.0, le=0.1)
    min_depth_fraction: float = Field(default=0.2, ge=0.0, le=1.0)
    depth_min_m: float = Field(default=0.1, ge=0.0)
    depth_max_m: float = Field(default=2.0, gt=0.0)
    model_path: str | None = None
    input_size_px: int = Field(default=640, ge=32)
    conf: float = Field(default=0.25, gt=0.0, le=1.0)
    iou: float = Field(default=0.45, gt=0.0, le=1.0)
    class_id: int | None = Field(default=None, ge=0)
    layout: Literal["auto", "v5", "v8"] = "auto"

    @model_validator(mode="after")
    def _model(self) -> DetectorConfig:
        if self.kind == "yolo" and not self.model_path:
            raise ValueError("detector kind 'yolo' needs model_path (an ONNX file)")
        return self


class PerceptionConfig(Section):
    """The `[perception]` section. ``socket_rate_hz``: how often the head camera's socket stage
    runs (service clock); ``log_interval_s``: at most one log line per reason in that time."""

    socket_rate_hz: float = Field(default=2.0, gt=0.0, le=30.0)
    log_interval_s: float = Field(default=5.0, gt=0.0)
    socket: SocketConfig = Field(default_factory=SocketConfig)
    cable: CableConfig = Field(default_factory=CableConfig)
    detector: DetectorConfig = Field(default_factory=DetectorConfig)
