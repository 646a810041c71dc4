"""Configuration of service/modeling (the `[modeling]` section): cable profiles, sampling and the
documented thresholds of the validity checks (see ``service.modeling.validity``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from service.config_base import Section


class CableProfile(Section):
    """`[modeling.profiles.<name>]`: one cable.

    cable_radius_m: the cable's outer radius; the samples are moved from the visible surface
    to the axis by (π/4) of it when the camera's position is known (0: not moved).
    plug_length_m: the rigid plug beyond the last cable point (perception removes its points; the
    ``cable_tip`` frame is moved this far along the tangent, to the plug's tip).
    d_min_m / d_max_m: the grasp window, arc length measured from the plug's tip (the
    ``cable_tip`` origin) along the sampled cable (paper III-D and IV).
    """

    plug_length_m: float = Field(ge=0.0, le=0.3)
    cable_radius_m: float = Field(default=0.0, ge=0.0, le=0.05)
    d_min_m: float = Field(gt=0.0, le=2.0)
    d_max_m: float = Field(gt=0.0, le=2.0)

    @model_validator(mode="after")
    def _window(self) -> CableProfile:
        if not self.d_min_m < self.d_max_m:
            raise ValueError(f"expected d_min_m < d_max_m, got {self.d_min_m} and {self.d_max_m}")
        return self


def implied_profile(
    preset: CableProfile, preset_plug_length_m: float, plug_length_m: float, radius_m: float
) -> CableProfile:
    """The modelling profile of a configured cable (``[sim.cable]``) made from its preset's:
    its plug length and radius, and the preset's grasp window moved by the change of plug length
    (d is measured from the plug's tip, so the stretch held behind the plug stays the same)."""
    shift = plug_length_m - preset_plug_length_m
    return CableProfile(
        plug_length_m=plug_length_m,
        cable_radius_m=radius_m,
        d_min_m=preset.d_min_m + shift,
        d_max_m=preset.d_max_m + shift,
    )


def _default_profiles() -> dict[str, CableProfile]:
    return {
        # The paper's values (IV): power 18-30 cm, HDMI 12-24 cm.
        "power": CableProfile(plug_length_m=0.05, cable_radius_m=0.004, d_min_m=0.18, d_max_m=0.30),
        "hdmi": CableProfile(plug_length_m=0.04, cable_radius_m=0.0035, d_min_m=0.12, d_max_m=0.24),
    }


class ModelingConfig(Section):
    """The `[modeling]` section. Units in every name.

    Thresholds (each check is in ``service.modeling.validity``):
    - min_points: distinct points a fit needs (3 is the algebraic minimum; fewer than ~20 cable
      points means the camera barely sees the cable).
    - min_y_extent_m: the cloud must span this much along world y (y is the model's variable).
    - max_residual_rms_m: RMS of the x and z residuals at equal y; the points lie on the cable's
      visible surface (radius 3-5 mm) with 1-3 mm depth noise, so ~5 mm is normal.
    - min_bend_radius_m: the fitted curve's sharpest bend; power and HDMI cables do not bend
      tighter than a few cm, a tighter fit is a fold or clutter.
    - cluster_cell_m: cube size of the cluster filter: only the connected cluster holding the
      cable is modelled (``service.modeling.clusters``).
    - fold_cell_m, fold_gap_m, fold_min_overlap_m: the fold test rasterises each projection
      into cells; a column of y holding two runs of cells separated by at least fold_gap_m, over
      at least fold_min_overlap_m of y, is a fold.
    - steep_span_m: the cloud is cut at the first column of y (from the tip) whose points spread
      over more than this in z or x: the cable turns steeper than about 60° from y there
      (``service.modeling.steep``).
    - s_shape_gain_m: a cubic whose RMS is this much lower than the quadratic's, with its
      inflection inside the inner s_shape_inner_fraction of the y extent, is an S shape.
    - box_min_m / box_max_m: the workspace in world; points outside are dropped while they are at
      most max_outside_fraction of the cloud, the cloud is rejected above that.
    - tip_window_m: p1 and the tangent there come from the quadratic refitted to the points
      within this much y of the tip (0: the whole-cloud fit); see ``service.modeling.tip``.
    - use_plug_tip / plug_length_tolerance_m: when perception identified the plug, the
      ``cable_tip`` origin is placed at its measured distance beyond p1 (within the tolerance of
      the profile's plug length) instead of the nominal length; and at the measured tip itself
      when that lies within plug_tip_offset_max_m of the tangent's line through p1
      (``service.modeling.tip.tip_origin_m``).
    - plug_axis_weight / plug_axis_max_deg: when perception identified the plug, the
      ``cable_tip`` x is the normalised weighted mean (1 - w) tangent + w plug axis, unless the
      two differ by more than plug_axis_max_deg (then the tangent alone; 0: never blended);
      ``service.modeling.tip.blend_plug_axis``.
    - plug_axis_refuse_deg / plug_tip_refuse_m: beyond these the model does not explain the
      measured plug and is refused (``service.modeling.validity.check_plug_agreement``): the
      tangent 20° off the plug's axis (the normal disagreement is at most 7-11°), the
      measured tip 3 cm off the tangent's line.
    - tangent: ``derivative`` takes the frames' x from the fitted curve's derivative at the
      sample; ``chord`` is the paper's l_i (p_i to p_i+1).
    - max_fit_points: a larger cloud is thinned by a uniform stride before everything else
      (0, the default: never). 2,500 points along 30-40 cm of cable are 60+ per cm: the coefficients
      vary by far less than the points' noise, and every stage costs in proportion.
    - thread_min_points: clouds this large are fitted in a worker thread (asyncio.to_thread);
      smaller ones on the event loop's thread, where the 100 Hz control loop runs: the default 0
      fits every cloud in a worker (even a small fit's Python takes milliseconds, which delay
      a control tick).
    """

    default_profile: str = "power"
    profiles: dict[str, CableProfile] = Field(default_factory=_default_profiles)
    sample_count: int = Field(default=10, ge=3, le=500)
    tangent: Literal["derivative", "chord"] = "derivative"
    min_points: int = Field(default=20, ge=3)
    min_y_extent_m: float = Field(default=0.05, gt=0.0)
    max_residual_rms_m: float = Field(default=0.012, gt=0.0)
    min_bend_radius_m: float = Field(default=0.04, gt=0.0)
    cluster_cell_m: float = Field(default=0.02, gt=0.0)
    fold_cell_m: float = Field(default=0.01, gt=0.0)
    fold_gap_m: float = Field(default=0.03, gt=0.0)
    fold_min_overlap_m: float = Field(default=0.03, ge=0.0)
    steep_span_m: float = Field(default=0.035, gt=0.0)
    s_shape_gain_m: float = Field(default=0.003, gt=0.0)
    tip_window_m: float = Field(default=0.15, ge=0.0)
    use_plug_tip: bool = True
    plug_length_tolerance_m: float = Field(default=0.03, ge=0.0)
    plug_tip_offset_max_m: float = Field(default=0.015, ge=0.0)
    plug_axis_weight: float = Field(default=0.34, ge=0.0, le=1.0)
    plug_axis_max_deg: float = Field(default=15.0, ge=0.0, le=90.0)
    plug_axis_refuse_deg: float = Field(default=20.0, gt=0.0, le=180.0)
    plug_tip_refuse_m: float = Field(default=0.03, gt=0.0)
    s_shape_inner_fraction: float = Field(default=0.8, gt=0.0, le=1.0)
    box_min_m: tuple[float, float, float] = (-1.5, -1.5, -1.0)
    box_max_m: tuple[float, float, float] = (1.5, 1.5, 2.0)
    max_outside_fraction: float = Field(default=0.02, ge=0.0, le=1.0)
    thread_min_points: int = Field(default=0, ge=0)
    max_fit_points: int = Field(default=0, ge=0)

    @model_validator(mode="after")
    def _consistent(self) -> ModelingConfig:
        if self.default_profile not in self.profiles:
            raise ValueError(
                f"default_profile {self.default_profile!r} is not one of the profiles "
                f"{sorted(self.profiles)}"
            )
        if any(lo >= hi for lo, hi in zip(self.box_min_m, self.box_max_m, strict=True)):
            raise ValueError(
                f"expected box_min_m < box_max_m, got {self.box_min_m}, {self.box_max_m}"
            )
        return self

    def profile(self, name: str) -> CableProfile:
        """The profile ``name``; KeyError lists the profiles that exist."""
        try:
            return self.profiles[name]
        except KeyError:
            raise KeyError(
                f"unknown cable profile {name!r}, expected one of {sorted(self.profiles)}"
            ) from None
