"""The report's PNG figures (matplotlib, Agg backend: no display needed).

- :func:`scene_snapshot`: one seeded scene at rest, both cameras rendered once with noise, then
  the service's own per-frame functions: the robot self-filter, ``extract_cable_cloud`` with the
  configured detector, ``cloud_message``, the modelling node's ``step``, and
  ``estimate_socket_pose`` on the head frame. Offline (no bus), the same code as the nodes.
- :func:`fig_wrist` (paper Fig. 5): the wrist frame, the detection box, the cloud projected.
- :func:`fig_head` (Fig. 6): the head frame, the detected hole, the socket frame's axes.
- :func:`fig_model` (Fig. 9): the cloud, the model's samples, the `cable_tip` and `cable` frames,
  in 3-D and on the model's two projection planes (x-y and z-y), the true centerline dashed.
- :func:`fig_alignment` (Fig. 11): position and angle error against time during alignment.
- :func:`fig_completion`: the completion-time distribution beside the paper's range.
- :func:`fig_scene_frames`: rendered frames of both cameras for a few seeds of each scene kind
  (clean, cluttered), as the sim cameras deliver them (noise included).
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")


@dataclass
class Snapshot:
    seed: int
    cable: str
    initial: str
    wrist: Any  # sim CameraModel
    head: Any
    wrist_color: np.ndarray
    head_color: np.ndarray
    cloud: Any  # CableCloud
    model: Any  # CableModel
    socket: Any  # SocketEstimate
    truth: Any


def _frame(cam: Any, world: Any):
    from sim.drivers import still_frame

    return still_frame(cam, world)


def scene_snapshot(seed: int, cable: str, initial: str, cfg: Any) -> Snapshot:
    """The perception and model of one scene (module docstring)."""
    from dataclasses import replace

    from service.clock import MonotonicClock
    from service.modeling.node import ModelingNode
    from service.perception.cable_cloud import extract_cable_cloud
    from service.perception.detectors import make_detector
    from service.perception.messages import cloud_message
    from service.perception.self_filter import SelfFilter
    from service.perception.socket_pose import estimate_socket_pose
    from sim.scenario import Scenario, make_world

    cable_arg = None if cable == cfg.sim.cable_name else cable  # the configuration's [sim.cable]
    scenario = Scenario.from_seed(seed, cable_arg, initial, cfg.sim)
    world = make_world(scenario)
    truth = world.truth()
    wrist, head = _frame(scenario.wrist, world), _frame(scenario.head, world)
    mask = SelfFilter().mask(truth.q_rad, wrist.intrinsics, wrist.T_world_camera)
    color, depth = wrist.color.copy(), wrist.depth_m.copy()
    color[mask], depth[mask] = 255, 0.0
    est = extract_cable_cloud(
        replace(wrist, color=color, depth_m=depth),
        make_detector(cfg.perception.detector),
        cfg.perception.cable,
    )
    cloud = cloud_message(est, 1)
    node = ModelingNode(cfg.modeling, None, MonotonicClock())
    node.profile = cable
    model = asyncio.run(node.step(cloud))
    sock = estimate_socket_pose(head, cfg.perception.socket)
    return Snapshot(
        seed,
        cable,
        initial,
        scenario.wrist,
        scenario.head,
        wrist.color,
        head.color,
        cloud,
        model,
        sock,
        truth,
    )


def _save(fig: Any, path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path.name


def _inside(uv: np.ndarray, z: np.ndarray, cam: Any) -> np.ndarray:
    k = cam.intrinsics
    u, v = uv[:, 0], uv[:, 1]
    return (z > 0) & (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)


def fig_wrist(s: Snapshot, path: Path) -> str:
    fig, ax = plt.subplots(figsize=(7, 5.4))
    ax.imshow(s.wrist_color)
    c = s.cloud
    if c.found and c.box_uv is not None:
        u0, v0, u1, v1 = c.box_uv
        ax.add_patch(
            plt.Rectangle(
                (u0, v0),
                u1 - u0,
                v1 - v0,
                fill=False,
                ec="yellow",
                lw=1.5,
                label=f"detection (score {c.box_score:.2f})",
            )
        )
        uv, z = s.wrist.project(np.asarray(c.points_m, dtype=float))
        keep = _inside(uv, z, s.wrist)
        ax.scatter(uv[keep, 0], uv[keep, 1], s=1, c="cyan", label=f"cloud ({len(c.points_m)} pts)")
        if c.center_pixel_uv is not None:
            ax.plot(*c.center_pixel_uv, "m+", ms=12, mew=2, label="center pixel")
    if s.model.valid:
        uv, z = s.wrist.project(np.asarray(s.model.samples_m))
        ax.plot(uv[:, 0], uv[:, 1], "r.-", ms=4, lw=1, label="model samples")
    ax.set_title(
        f"wrist camera, seed {s.seed} ({s.cable}, {s.initial}): "
        + ("cable found" if c.found else f"not found: {c.reason[:50]}"),
        fontsize=9,
    )
    ax.legend(loc="lower right", fontsize=7)
    ax.axis("off")
    return _save(fig, path)


def _axes_uv(cam: Any, T: np.ndarray, length_m: float) -> tuple[np.ndarray, list[np.ndarray]]:
    o = T[:3, 3]
    uv0, _ = cam.project(o[None])
    return uv0[0], [cam.project((o + length_m * T[:3, i])[None])[0][0] for i in range(3)]


def fig_head(s: Snapshot, path: Path) -> str:
    fig, ax = plt.subplots(figsize=(7, 5.4))
    ax.imshow(s.head_color)
    e = s.socket
    if e.found:
        u, v = e.pixel_uv
        ax.add_patch(plt.Circle((u, v), e.radius_px, fill=False, ec="yellow", lw=1.5))
        o, ends = _axes_uv(s.head, e.T_world_socket, 0.05)
        for i, end in enumerate(ends):
            ax.plot(
                [o[0], end[0]],
                [o[1], end[1]],
                color=AXIS_COLORS[i],
                lw=2,
                label=f"target_socket {'xyz'[i]}",
            )
        err_mm = 1e3 * np.linalg.norm(e.T_world_socket[:3, 3] - s.truth.T_world_target[:3, 3])
        title = (
            f"head camera: hole found (confidence {e.confidence:.2f}, "
            f"{err_mm:.1f} mm from the true centre)"
        )
    else:
        title = f"head camera: socket not found: {e.reason[:60]}"
    tu, _ = s.head.project(s.truth.T_world_target[:3, 3][None])
    ax.plot(tu[0, 0], tu[0, 1], "wx", ms=8, label="true target centre")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower right", fontsize=7)
    ax.axis("off")
    return _save(fig, path)


def _frame_arrows(ax: Any, T: np.ndarray, length_m: float, name: str, dims=(0, 1, 2)) -> None:
    o = T[:3, 3]
    for i in range(3):
        d = length_m * T[:3, i]
        ax.quiver(*o[list(dims)], *d[list(dims)], color=AXIS_COLORS[i], lw=1.5)
    ax.text(*o[list(dims)], f" {name}", fontsize=7)


def _cube(ax: Any, pts: np.ndarray) -> None:
    """Equal scales on the three axes of a 3-D plot (frames keep their right angles)."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.05)
    ax.set_xlim(c[0] - half, c[0] + half)
    ax.set_ylim(c[1] - half, c[1] + half)
    ax.set_zlim(c[2] - half, c[2] + half)
    ax.set_box_aspect((1, 1, 1))


def fig_model(s: Snapshot, path: Path) -> str:
    m, c = s.model, s.cloud
    fig = plt.figure(figsize=(14, 4.6))
    fig.subplots_adjust(wspace=0.35)
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    pts = np.asarray(c.points_m, dtype=float)
    true = s.truth.centerline_m[: max(2, len(s.truth.centerline_m) // 2)]
    if len(pts):
        sub = pts[:: max(1, len(pts) // 1500)]
        ax3.scatter(sub[:, 0], sub[:, 1], sub[:, 2], s=1, c="0.6", label="cloud")
    ax3.plot(true[:, 0], true[:, 1], true[:, 2], "k--", lw=1, label="true centerline")
    if m.valid:
        p = np.asarray(m.samples_m)
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], "r.-", ms=4, label="model samples")
        for T, name in ((m.T_world_tip, "cable_tip"), (m.T_world_grasp, "cable")):
            if T is not None:
                _frame_arrows(ax3, T.matrix(), 0.04, name)
    _cube(ax3, np.vstack([true, np.asarray(m.samples_m).reshape(-1, 3)]))
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.legend(fontsize=7, loc="upper left")
    for k, (dim, eq) in enumerate(((0, "x = a0 + a1 y + a2 y²"), (2, "z = b0 + b1 y + b2 y²"))):
        ax = fig.add_subplot(1, 3, 2 + k)
        if len(pts):
            ax.plot(pts[:, 1], pts[:, dim], ",", color="0.6")
        ax.plot(true[:, 1], true[:, dim], "k--", lw=1)
        if m.valid:
            p = np.asarray(m.samples_m)
            coef = m.a if dim == 0 else m.b
            y = np.linspace(p[:, 1].min(), p[:, 1].max(), 50)
            ax.plot(y, coef[0] + coef[1] * y + coef[2] * y * y, "r-", lw=1)
            ax.plot(p[:, 1], p[:, dim], "r.", ms=4)
        ax.set_xlabel("y [m]")
        ax.set_ylabel(f"{'xz'[k]} [m]")
        ax.set_title(eq, fontsize=9)
    status = "valid" if m.valid else f"invalid: {m.reason[:50]}"
    fig.suptitle(f"cable model, seed {s.seed} ({s.cable}, {s.initial}): {status}", fontsize=10)
    return _save(fig, path)


def last_attempt(align_trace: list, truth_trace: list) -> tuple[np.ndarray, np.ndarray]:
    """The last ALIGN goal's samples and the truth's over the same span, both as rows
    (t since that goal began, position error, rotation error)."""
    if not align_trace:
        return np.empty((0, 3)), np.empty((0, 3))
    goal = align_trace[-1][0]
    a = np.array([row[1:] for row in align_trace if row[0] == goal], dtype=float)
    t0, t1 = a[0, 0], a[-1, 0]
    tt = np.asarray(truth_trace, dtype=float).reshape(-1, 3)
    tt = tt[(tt[:, 0] >= t0 - 0.2) & (tt[:, 0] <= t1 + 0.2)]
    a[:, 0] -= t0
    tt[:, 0] -= t0
    return a, tt


def fig_alignment(trials: dict[str, dict], path: Path, tol=(0.01, 0.02)) -> str:
    """``trials``: cable -> one trial record (dict) with its align and truth traces."""
    fig, (ax_p, ax_r) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for k, (cable, tr) in enumerate(sorted(trials.items())):
        color = f"C{k}"
        a, tt = last_attempt(tr["align_trace"], tr["truth_trace"])
        if len(a):
            ax_p.plot(a[:, 0], 100 * a[:, 1], color=color, label=f"{cable} (controller's estimate)")
            ax_r.plot(a[:, 0], a[:, 2], color=color)
        if len(tt):
            ax_p.plot(tt[:, 0], 100 * tt[:, 1], "--", color=color, lw=1, label=f"{cable} (truth)")
            ax_r.plot(tt[:, 0], tt[:, 2], "--", color=color, lw=1)
    ax_p.axhline(100 * tol[0], color="0.5", lw=0.8, ls=":")
    ax_r.axhline(tol[1], color="0.5", lw=0.8, ls=":")
    ax_p.set_ylabel("tip position error [cm]")
    ax_r.set_ylabel("tip angle error [rad]")
    ax_r.set_xlabel("time since the (last) alignment goal began [s, simulated]")
    ax_p.legend(fontsize=7)
    ax_p.set_title("pose alignment (thresholds dotted: 1 cm, 0.02 rad)", fontsize=9)
    return _save(fig, path)


def fig_completion(plug: dict[str, Any], path: Path, paper: dict[str, float]) -> str:
    rows = plug["trials"]
    ok = [r["total_s"] for r in rows if r["success"]]
    bad = [r["total_s"] for r in rows if not r["success"]]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    bins = np.linspace(0, max([*ok, *bad, paper["completion_max_s"]]) * 1.05, 30)
    ax.hist(
        [ok, bad],
        bins=bins,
        stacked=True,
        color=["tab:green", "tab:red"],
        label=[f"success ({len(ok)})", f"failure ({len(bad)}, time to failure)"],
    )
    ax.axvspan(
        paper["completion_min_s"],
        paper["completion_max_s"],
        color="0.85",
        zorder=0,
        label="paper: min..max on hardware",
    )
    ax.axvline(paper["completion_mean_s"], color="0.4", ls="--", lw=1, label="paper mean")
    ax.set_xlabel("completion time [s, simulated]")
    ax.set_ylabel("trials")
    ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.legend(fontsize=7)
    return _save(fig, path)


def fig_grasp_models(trials: list[dict[str, Any]], path: Path) -> str:
    """Experiment 1: per initial state, the cloud and the model the service held when the grasp
    phase began, on the model's two planes (x-y above, z-y below), the grasp point marked."""
    fig, axes = plt.subplots(
        2, max(1, len(trials)), figsize=(4 * max(1, len(trials)), 6), squeeze=False
    )
    for k, tr in enumerate(trials):
        m = tr["extra"].get("model_at_grasp") or {}
        cloud = np.asarray(tr["extra"].get("cloud_at_grasp_m", []), dtype=float).reshape(-1, 3)
        samples = np.asarray(m.get("samples_m", []), dtype=float).reshape(-1, 3)
        for row, dim in enumerate((0, 2)):
            ax = axes[row][k]
            if len(cloud):
                ax.plot(cloud[:, 1], cloud[:, dim], ",", color="0.6")
            if m.get("valid") and len(samples):
                ax.plot(samples[:, 1], samples[:, dim], "r.-", ms=4)
                g = m.get("grasp_index", -1)
                if 0 <= g < len(samples):
                    ax.plot(samples[g, 1], samples[g, dim], "bo", ms=7, mfc="none")
            ax.set_xlabel("y [m]")
            ax.set_ylabel(f"{'xz'[row]} [m]")
        ok = "grasped" if tr["success"] else "not grasped"
        axes[0][k].set_title(f"{tr['initial']} (seed {tr['seed']}): {ok}", fontsize=9)
    fig.suptitle(
        "the model at Initialize (red), its grasp sample (blue), the cloud (grey)", fontsize=10
    )
    fig.tight_layout()
    return _save(fig, path)


def fig_scene_frames(
    path: Path, cfg: Any, seeds: tuple[int, ...] = (0, 1, 2), kinds=("clean", "cluttered")
) -> str:
    """A grid: one row per (scene kind, camera), one column per seed."""
    from sim.scenario import Scenario, make_world

    rows = [(k, cam) for k in kinds for cam in ("wrist", "head")]
    fig, axes = plt.subplots(len(rows), len(seeds), figsize=(3.2 * len(seeds), 2.5 * len(rows)))
    axes = np.atleast_2d(axes)
    for j, seed in enumerate(seeds):
        for kind in kinds:
            sim = cfg.sim.model_copy(update={"scene": kind})
            scenario = Scenario.from_seed(seed, None, "random", sim)
            world = make_world(scenario)
            for i, (k, cam) in enumerate(rows):
                if k != kind:
                    continue
                ax = axes[i, j]
                ax.imshow(_frame(world.cameras[cam], world).color)
                ax.set_title(f"{kind}, {cam}, seed {seed}", fontsize=8)
                ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path.name
