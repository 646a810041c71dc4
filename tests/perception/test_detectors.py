"""Cable detectors: the classical one on synthetic scenes; the YOLO path with tiny ONNX models
built here whose outputs are constants known in advance (decoding, letterbox, NMS)."""

from __future__ import annotations

import cv2
import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper
from synthetic_scenes import wrist_frame

from service.perception.config import DetectorConfig
from service.perception.detectors import ClassicalCableDetector, DetectorError, make_detector
from service.perception.detectors.yolo_decode import letterbox
from service.perception.detectors.yolo_onnx import YoloOnnxDetector


def test_classical_box_contains_the_cable():
    frame, truth = wrist_frame()
    dets = ClassicalCableDetector().detect(frame.color)
    assert dets
    u0, v0, u1, v1 = dets[0].box_uv
    T_cw = np.linalg.inv(frame.T_world_camera)
    p = truth.centerline_m @ T_cw[:3, :3].T + T_cw[:3, 3]
    k = frame.intrinsics
    u, v = k.fx * p[:, 0] / p[:, 2] + k.cx, k.fy * p[:, 1] / p[:, 2] + k.cy
    inside = (u >= u0) & (u <= u1) & (v >= v0) & (v <= v1)
    assert inside.all()
    assert 0 < dets[0].score <= 1


def test_classical_ignores_round_blobs_and_light_scenes():
    img = np.full((480, 640, 3), 210, np.uint8)
    assert ClassicalCableDetector().detect(img) == []
    cv2.circle(img, (300, 200), 40, (20, 20, 20), -1)
    cv2.rectangle(img, (50, 50), (120, 120), (20, 20, 20), -1)
    assert ClassicalCableDetector().detect(img) == []
    cv2.line(img, (400, 400), (620, 300), (20, 20, 20), 8)
    dets = ClassicalCableDetector().detect(img)
    assert len(dets) == 1 and dets[0].box_uv[0] <= 400 and dets[0].box_uv[2] >= 620
    # the detection carries the cable's pixels: the line's, not the disc's or the square's
    u0, v0, u1, v1 = (int(b) for b in dets[0].box_uv)
    line = np.zeros(img.shape[:2], np.uint8)
    cv2.line(line, (400, 400), (620, 300), 255, 8)
    got = dets[0].mask > 0
    assert got.shape == (v1 - v0, u1 - u0)
    assert (got & (line[v0:v1, u0:u1] > 0)).sum() >= 0.95 * got.sum()
    assert got.sum() >= 0.8 * (line[v0:v1, u0:u1] > 0).sum()


def test_classical_bad_images_give_nothing():
    det = ClassicalCableDetector()
    assert det.detect(np.zeros((480, 640), np.uint8)) == []
    assert det.detect(np.zeros((480, 640, 3), np.uint8)) == []  # all dark: no contrast


# -- YOLO ----------------------------------------------------------------------------------


def constant_model(path, out: np.ndarray, size: int) -> str:
    """An ONNX graph (1, 3, size, size) -> ``out``: the input's mean times 0, plus a constant."""
    nodes = [
        helper.make_node("ReduceMean", ["x"], ["m"], keepdims=1),
        helper.make_node("Reshape", ["m", "shape"], ["m3"]),
        helper.make_node("Mul", ["m3", "zero"], ["z"]),
        helper.make_node("Add", ["z", "const"], ["y"]),
    ]
    graph = helper.make_graph(
        nodes,
        "constant_yolo",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, list(out.shape))],
        initializer=[
            numpy_helper.from_array(np.array([1, 1, 1], np.int64), "shape"),
            numpy_helper.from_array(np.zeros((1, 1, 1), np.float32), "zero"),
            numpy_helper.from_array(out.astype(np.float32), "const"),
        ],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return str(path)


SIZE = 320  # a 640x480 image letterboxes with scale 0.5 and 40 px of padding top and bottom
IMAGE = np.full((480, 640, 3), 200, np.uint8)


def to_input(box_uv):
    """An image box (u0, v0, u1, v1) -> the letterboxed input's (cx, cy, w, h)."""
    u0, v0, u1, v1 = box_uv
    return [(u0 + u1) / 4, (v0 + v1) / 4 + 40, (u1 - u0) / 2, (v1 - v0) / 2]


ROWS = [  # image box, class scores (C = 2), objectness
    ((100, 100, 300, 200), (0.9, 0.1), 0.95),  # best cable
    ((104, 102, 300, 204), (0.8, 0.1), 0.95),  # duplicate of it: NMS drops it
    ((400, 300, 600, 460), (0.7, 0.2), 0.9),  # a second cable
    ((10, 10, 50, 50), (0.1, 0.05), 0.9),  # below the threshold
    ((200, 20, 260, 80), (0.1, 0.85), 0.9),  # class 1
]


def v5_output(n_pad=20):
    rows = [to_input(b) + [obj] + list(c) for b, c, obj in ROWS]
    rows += [[0, 0, 1, 1, 0.0, 0.0, 0.0]] * n_pad  # empty anchors
    return np.array([rows], np.float32)


def v8_output(n_pad=20):
    rows = [to_input(b) + [c[0] * obj, c[1] * obj] for b, c, obj in ROWS]
    rows += [[0, 0, 1, 1, 0.0, 0.0]] * n_pad
    return np.array([rows], np.float32).transpose(0, 2, 1)


def test_letterbox_geometry():
    img, lb = letterbox(IMAGE, SIZE)
    assert img.shape == (SIZE, SIZE, 3) and lb.scale == 0.5 and (lb.pad_u, lb.pad_v) == (0, 40)
    assert (img[:40] == 114).all() and (img[-40:] == 114).all() and (img[40:280] == 200).all()


@pytest.mark.parametrize("layout", ["v5", "v8"])
@pytest.mark.parametrize("explicit", [True, False])
def test_yolo_decodes_boxes_back_to_the_image(tmp_path, layout, explicit):
    out = v5_output() if layout == "v5" else v8_output()
    path = constant_model(tmp_path / "m.onnx", out, SIZE)
    det = YoloOnnxDetector(
        path,
        input_size_px=SIZE,
        conf=0.25,
        iou=0.45,
        class_id=0,
        layout=layout if explicit else "auto",
    )
    dets = det.detect(IMAGE)
    assert [d.class_id for d in dets] == [0, 0]
    np.testing.assert_allclose(dets[0].box_uv, (100, 100, 300, 200), atol=1e-3)
    np.testing.assert_allclose(dets[1].box_uv, (400, 300, 600, 460), atol=1e-3)
    assert dets[0].score == pytest.approx(0.9 * 0.95, abs=1e-5)
    any_class = YoloOnnxDetector(path, input_size_px=SIZE, conf=0.25, iou=0.45, layout=layout)
    assert sorted(d.class_id for d in any_class.detect(IMAGE)) == [0, 0, 1]


def test_yolo_runs_through_make_detector_and_the_cable_stage(tmp_path):
    path = constant_model(tmp_path / "m.onnx", v8_output(), SIZE)
    det = make_detector(
        DetectorConfig(kind="yolo", model_path=path, input_size_px=SIZE, class_id=0)
    )
    assert isinstance(det, YoloOnnxDetector)
    assert len(det.detect(IMAGE)) == 2


def test_yolo_setup_errors(tmp_path):
    with pytest.raises(DetectorError, match="does not exist"):
        YoloOnnxDetector(tmp_path / "missing.onnx")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(DetectorError, match="cannot load"):
        YoloOnnxDetector(bad)
    with pytest.raises(ValueError, match="model_path"):
        DetectorConfig(kind="yolo")


def test_yolo_bad_image_gives_nothing(tmp_path):
    det = YoloOnnxDetector(
        constant_model(tmp_path / "m.onnx", v5_output(), SIZE), input_size_px=SIZE
    )
    assert det.detect(np.zeros((10, 10), np.uint8)) == []
    assert det.last_error
