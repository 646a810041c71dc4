"""`cableplug bench perception-real --data DIR`: the cable detector on real camera images.

The folders under DIR are recognised by their layout (any depth below DIR):

- **masks per cable** (the Ariadne layout): ``NNNNN.jpg`` with ``NNNNN_mask_all.png`` (every
  cable) and ``NNNNN_mask_K.png`` (cable K);
- **union masks** (the mBEST layout): ``images/imgN.*`` with ``gt_masks/imgN.png`` (255 =
  cable); the cables of one mask are told apart by colour (two clusters of the mask's pixels in
  CIELAB chroma, kept apart when their centres differ by more than ``SPLIT_DELTA_E``; ropes of
  different colours crossing each other), else by connected components;
- **no masks**: a folder ``rgb`` of images; with ``--centrelines FILE`` (JSON: per image name, a
  polyline per cable and ``band_px``) a pixel within the band of a polyline is on that cable;
- **negatives with depth** (RGB-D frames without a cable): ``X_color.*`` with ``X_depth.*``,
  X one of TUM (uint16 / 5000 m), SUN (uint16, bits rotated by 3, mm) or NYU (raw Kinect
  disparity d, z = 351.3 / (1092.5 - d) m, 2047 = no return), with those datasets' nominal
  colour intrinsics. They run with their depth (the width and workspace tests) and without.

Per set: found (a cable reported), precision (share of the chosen pixels within ``TOL_PX`` of a
cable's mask, or within the band of a centreline), coverage (share of that cable, the one
holding most chosen pixels, within ``TOL_PX`` of a chosen pixel), "on a cable" (precision >=
0.9 and coverage >= 0.5), false "found" on the negatives, and the detector's time per image
(thread CPU, median and p99). ``--grid G.png``: the overlays (chosen cable green, rejected
candidates red with their reasons) of a few images per set, the worst first; ``--markdown``:
the table as markdown; ``--json``: every figure and every image's.
"""

from __future__ import annotations

import argparse
import json
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from service.cli.output import add_json_arg, progress, table, write_json

TOL_PX = 2
SPLIT_DELTA_E = 20.0
IMAGE_EXT = (".jpg", ".jpeg", ".png", ".ppm", ".bmp")
GRID_PER_SET = 4
TILE_W = 360


@dataclass
class ImageCase:
    """One image: its path, and what is known about its cables (none: a negative)."""

    color: Path
    instances: list | None = None  # callables -> list of bool masks, or None
    centrelines: dict | None = None
    band_px: float = 0.0
    depth: tuple | None = None  # (depth_m, Intrinsics) for the RGB-D negatives
    negative: bool = False


@dataclass
class Dataset:
    name: str
    kind: str
    cases: list[ImageCase] = field(default_factory=list)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "perception-real", help="the cable detector on real images (masks, centrelines)"
    )
    p.add_argument("--data", required=True, metavar="DIR", help="folder of image sets")
    p.add_argument("--centrelines", metavar="FILE", help="JSON centrelines for sets without masks")
    p.add_argument("--limit", type=int, default=0, help="at most this many images per set")
    p.add_argument("--grid", metavar="G.png", help="write a grid of overlays")
    p.add_argument("--markdown", metavar="M.md", help="write the table as markdown")
    add_json_arg(p)
    p.set_defaults(func=run)


# -- layouts ----------------------------------------------------------------------------------


def _imread(path: Path, flags=None):
    import cv2

    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED if flags is None else flags)


def find_datasets(root: Path, centrelines: dict | None) -> list[Dataset]:
    """Every recognised set below ``root`` (module docstring), sorted by name."""
    sets = []
    for d in sorted(p for p in [root, *root.rglob("*")] if p.is_dir()):
        name = str(d.relative_to(root)) if d != root else d.name
        files = {f.name for f in d.iterdir() if f.is_file()}
        ariadne = sorted(f for f in files if re.fullmatch(r"\d{5}\.jpg", f))
        if ariadne and any(f.endswith("_mask_all.png") for f in files):
            sets.append(Dataset(name, "masks per cable", [_ariadne_case(d, f) for f in ariadne]))
        elif (d / "images").is_dir() and (d / "gt_masks").is_dir():
            sets.append(Dataset(name, "union masks", _mbest_cases(d)))
        elif d.name == "rgb":
            imgs = sorted(f for f in files if f.lower().endswith(IMAGE_EXT))
            lines = (centrelines or {}).get("images", {})
            band = float((centrelines or {}).get("band_px", 0.0))
            cases = [ImageCase(d / f, centrelines=lines.get(f), band_px=band) for f in imgs]
            sets.append(Dataset(name, "centrelines" if lines else "no truth", cases))
        elif any(re.fullmatch(r"(TUM|SUN|NYU)_color\.\w+", f) for f in files):
            sets.append(Dataset(name, "negatives (RGB-D)", _negative_cases(d, files)))
    return sets


def _ariadne_case(d: Path, f: str) -> ImageCase:
    stem = f[:-4]

    def instances(_rgb):
        masks = sorted(d.glob(f"{stem}_mask_[0-9]*.png"))
        return [_imread(m, 0) > 127 for m in masks]

    return ImageCase(d / f, instances=instances)


def _mbest_cases(d: Path) -> list[ImageCase]:
    cases = []
    for img in sorted((d / "images").iterdir(), key=lambda p: _natural(p.name)):
        gt = d / "gt_masks" / (img.stem + ".png")
        if img.suffix.lower() in IMAGE_EXT and gt.exists():
            cases.append(
                ImageCase(img, instances=lambda rgb, g=gt: split_union(_imread(g, 0), rgb))
            )
    return cases


def _natural(s: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", s)]


# nominal colour intrinsics of the datasets' sensors (fx, fy, cx, cy)
_NEGATIVE_K = {
    "TUM": (517.3, 516.5, 318.6, 255.3),
    "SUN": (518.9, 519.5, 325.6, 253.7),
    "NYU": (518.9, 519.5, 325.6, 253.7),
}


def _negative_cases(d: Path, files: set[str]) -> list[ImageCase]:
    from drivers.protocol import Intrinsics

    cases = []
    for tag in ("TUM", "SUN", "NYU"):
        color = next((d / f for f in sorted(files) if f.startswith(f"{tag}_color.")), None)
        depth = next((d / f for f in sorted(files) if f.startswith(f"{tag}_depth.")), None)
        if color is None or depth is None:
            continue
        z = negative_depth_m(tag, _imread(depth))
        fx, fy, cx, cy = _NEGATIVE_K[tag]
        k = Intrinsics(z.shape[1], z.shape[0], fx, fy, cx, cy)
        cases.append(ImageCase(color, depth=(z, k), negative=True))
    return cases


def negative_depth_m(tag: str, raw: np.ndarray) -> np.ndarray:
    """Metres (0: no return) of a TUM, SUN or NYU raw depth image (module docstring)."""
    r = raw.astype(np.uint32)
    if tag == "TUM":
        return (r / 5000.0).astype(np.float32)
    if tag == "SUN":
        mm = ((r >> 3) | (r << 13)) & 0xFFFF
        return (mm / 1000.0).astype(np.float32)
    d = r.astype(np.float64)
    z = np.where(d < 2047, 351.3 / np.maximum(1092.5 - d, 1e-6), 0.0)
    return np.where((z > 0) & (z < 10.0), z, 0.0).astype(np.float32)


def split_union(gt: np.ndarray, rgb: np.ndarray) -> list[np.ndarray]:
    """The cables of a union mask: two colour clusters when their CIELAB chroma centres differ
    by more than SPLIT_DELTA_E, else the mask's connected components."""
    import cv2

    m = gt > 127
    if m.sum() < 20:
        return []
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB)[m][:, 1:].astype(np.float32)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.5)
    cv2.setRNGSeed(0)
    _, lbl, centres = cv2.kmeans(lab, 2, None, crit, 3, cv2.KMEANS_PP_CENTERS)
    if float(np.linalg.norm(centres[0] - centres[1])) > SPLIT_DELTA_E:
        out = []
        for k in range(2):
            inst = np.zeros_like(m)
            inst[m] = lbl.ravel() == k
            # a cluster's stray pixels (highlights, edges) join it back only where they touch it
            inst = cv2.morphologyEx(
                inst.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)
            )
            out.append((inst > 0) & m)
        return out
    n, lab_cc = cv2.connectedComponents(m.astype(np.uint8), connectivity=8)
    return [lab_cc == i for i in range(1, n)]


# -- figures ----------------------------------------------------------------------------------


def _near(mask: np.ndarray, r_px: float) -> np.ndarray:
    import cv2

    r = int(np.ceil(r_px))
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return cv2.dilate(mask.astype(np.uint8), k) > 0


def score_masks(sel: np.ndarray, instances: list[np.ndarray]) -> tuple[float, float]:
    """(precision, coverage) of the chosen pixels against cable masks (TOL_PX)."""
    if not sel.any() or not instances:
        return 0.0, 0.0
    union = np.zeros_like(sel)
    for m in instances:
        union |= m
    prec = float((sel & _near(union, TOL_PX)).sum() / sel.sum())
    best = max(instances, key=lambda m: int((sel & _near(m, TOL_PX)).sum()))
    cov = float((best & _near(sel, TOL_PX)).sum() / max(best.sum(), 1))
    return prec, cov


def score_centrelines(sel: np.ndarray, lines: dict, band_px: float) -> tuple[float, float]:
    """(precision, coverage) against hand-drawn centrelines: a chosen pixel within ``band_px``
    of a polyline is on that cable; coverage: the share of that cable's polyline (sampled per
    pixel) within ``band_px`` of a chosen pixel."""
    import cv2

    if not sel.any() or not lines:
        return 0.0, 0.0
    bands, paths = [], []
    for pts in lines.values():
        p = np.asarray(pts, np.float64)
        b = np.zeros(sel.shape, np.uint8)
        cv2.polylines(b, [p.astype(np.int32).reshape(-1, 1, 2)], False, 1, 2 * int(band_px) + 1)
        bands.append(b > 0)
        paths.append(_resample(p))
    union = np.any(bands, axis=0)
    prec = float((sel & union).sum() / sel.sum())
    i = int(np.argmax([(sel & b).sum() for b in bands]))
    near = _near(sel, band_px)
    h, w = sel.shape
    q = np.round(paths[i]).astype(int)
    q = q[(q[:, 0] >= 0) & (q[:, 0] < w) & (q[:, 1] >= 0) & (q[:, 1] < h)]
    cov = float(near[q[:, 1], q[:, 0]].mean()) if len(q) else 0.0
    return prec, cov


def _resample(p: np.ndarray) -> np.ndarray:
    seg = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.arange(0.0, s[-1], 1.0)
    return np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])


def run_case(case: ImageCase, cfg) -> dict:
    """One image through the detector: found, reason, precision, coverage, time."""
    import cv2

    from service.perception.cable_instances import find_cable

    bgr = _imread(case.color, cv2.IMREAD_COLOR)
    if bgr is None:
        return {"image": str(case.color), "error": "unreadable"}
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    depth, k = case.depth if case.depth is not None else (None, None)
    if depth is not None and depth.shape != rgb.shape[:2]:
        depth = cv2.resize(depth, (rgb.shape[1], rgb.shape[0]), interpolation=cv2.INTER_NEAREST)
    t0 = time.thread_time()
    choice = find_cable(rgb, cfg, depth, k)
    dt = time.thread_time() - t0
    out = {"image": case.color.name, "found": choice.found, "reason": choice.reason, "ms": dt * 1e3}
    if case.negative:
        out["found_without_depth"] = find_cable(rgb, cfg).found
    if choice.found and not case.negative:
        sel = choice.full_mask(rgb) > 0
        if case.instances is not None:
            out["precision"], out["coverage"] = score_masks(sel, case.instances(rgb))
        elif case.centrelines:
            out["precision"], out["coverage"] = score_centrelines(
                sel, case.centrelines, case.band_px
            )
    out["_choice"], out["_rgb"] = choice, rgb
    return out


def summarize(ds: Dataset, rows: list[dict]) -> dict:
    ok = [r for r in rows if "error" not in r]
    ms = np.array([r["ms"] for r in ok]) if ok else np.zeros(0)
    s = {
        "set": ds.name,
        "kind": ds.kind,
        "images": len(ok),
        "found": sum(r["found"] for r in ok),
        "ms_median": float(np.median(ms)) if ms.size else None,
        "ms_p99": float(np.percentile(ms, 99)) if ms.size else None,
    }
    if ds.kind.startswith("negatives"):
        s["false_found"] = s["found"]
        s["false_found_without_depth"] = sum(r["found_without_depth"] for r in ok)
        return s
    scored = [r for r in ok if "precision" in r]
    if scored or ds.kind != "no truth":
        prec = np.array([r.get("precision", 0.0) for r in ok])
        cov = np.array([r.get("coverage", 0.0) for r in ok])
        found = np.array([r["found"] for r in ok])
        s |= {
            "precision_median": float(np.median(prec[found])) if found.any() else None,
            "precision_mean": float(np.mean(prec[found])) if found.any() else None,
            "precision_ge_0.9": float(np.mean(found & (prec >= 0.9))) if ok else None,
            "coverage_median": float(np.median(cov[found])) if found.any() else None,
            "on_a_cable": float(np.mean(found & (prec >= 0.9) & (cov >= 0.5))) if ok else None,
        }
    return s


def _fmt(v, pct=False):
    if v is None:
        return "-"
    if pct:
        return f"{100 * v:.0f} %"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


HEADERS = [
    "set",
    "truth",
    "images",
    "found",
    "precision median",
    "precision >= 0.9",
    "coverage median",
    "on a cable (p >= 0.9, c >= 0.5)",
    "false found (with depth / image only)",
    "ms median / p99",
]


def table_rows(summaries: list[dict]) -> list[list[str]]:
    rows = []
    for s in summaries:
        neg = "false_found" in s
        rows.append(
            [
                s["set"],
                s["kind"],
                str(s["images"]),
                str(s["found"]),
                _fmt(s.get("precision_median")),
                _fmt(s.get("precision_ge_0.9"), True),
                _fmt(s.get("coverage_median")),
                _fmt(s.get("on_a_cable"), True),
                f"{s['false_found']} / {s['false_found_without_depth']}" if neg else "-",
                f"{_fmt(s['ms_median'])} / {_fmt(s['ms_p99'])}",
            ]
        )
    return rows


def markdown(rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(HEADERS) + " |", "|" + " --- |" * len(HEADERS)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def grid_image(per_set: list[tuple[Dataset, list[dict]]]) -> np.ndarray | None:
    """Overlays of up to GRID_PER_SET images per set (worst first), one row per set."""
    import cv2

    from service.perception.overlay import draw_choice

    rows = []
    for ds, results in per_set:
        ok = [r for r in results if "_choice" in r]
        worst = sorted(ok, key=_badness)[:GRID_PER_SET]
        tiles = []
        for r in worst:
            img = draw_choice(r["_rgb"], r["_choice"])
            h, w = img.shape[:2]
            tile = cv2.resize(
                img, (TILE_W, int(round(h * TILE_W / w))), interpolation=cv2.INTER_AREA
            )
            tile = cv2.resize(tile, (TILE_W, 270)) if tile.shape[0] != 270 else tile
            label = f"{ds.name}/{r['image']}"
            if "precision" in r:
                label += f" p {r['precision']:.2f} c {r['coverage']:.2f}"
            cv2.putText(tile, label[:60], (4, 262), 0, 0.4, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(tile, label[:60], (4, 262), 0, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
            tiles.append(tile)
        while tiles and len(tiles) < GRID_PER_SET:
            tiles.append(np.zeros_like(tiles[0]))
        if tiles:
            rows.append(np.hstack(tiles))
    return np.vstack(rows) if rows else None


def _badness(r: dict) -> tuple:
    """Sort key: a negative found, a miss, then by precision and coverage, worst first."""
    if r.get("found") and "precision" not in r:
        return (0, 0.0)
    if not r.get("found"):
        return (1, 0.0)
    return (2, min(r["precision"], r["coverage"]))


def run(args: argparse.Namespace) -> int:
    import cv2

    from service.config import ServiceConfig

    cv2.setNumThreads(1)
    root = Path(args.data)
    if not root.is_dir():
        progress(f"--data: {root} is not a folder")
        return 2
    lines = None
    if args.centrelines:
        try:
            lines = json.loads(Path(args.centrelines).read_text())
        except (OSError, ValueError) as e:
            progress(f"--centrelines: cannot read {args.centrelines}: {e}")
            return 2
    sets = find_datasets(root, lines)
    if not sets:
        progress(f"--data: no known image set under {root}")
        return 2
    from service.perception import skeleton

    skeleton.warm_up()
    cfg = ServiceConfig().perception.detector
    per_set, summaries = [], []
    for ds in sets:
        cases = ds.cases[: args.limit] if args.limit > 0 else ds.cases
        progress(f"{ds.name}: {len(cases)} images ({ds.kind})")
        results = [run_case(c, cfg) for c in cases]
        per_set.append((ds, results))
        summaries.append(summarize(ds, results))
    rows = table_rows(summaries)
    print(table(HEADERS, rows))
    if args.markdown:
        Path(args.markdown).write_text(markdown(rows))
    if args.grid:
        img = grid_image(per_set)
        if img is not None:
            cv2.imwrite(args.grid, cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    images = [
        {k: v for k, v in r.items() if not k.startswith("_")} | {"set": ds.name}
        for ds, results in per_set
        for r in results
    ]
    write_json(args.json, {"summary": summaries, "images": images})
    return 0
