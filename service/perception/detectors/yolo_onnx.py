"""The paper's detector: a YOLO network (the user's ONNX export) run through OpenCV's DNN module.

Pre-processing: letterbox to a square ``input_size_px`` (gray padding), RGB, scaled to [0, 1],
NCHW. Post-processing: ``yolo_decode.decode`` (v5 or v8 layout, NMS, boxes back to the image).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from service.perception.detectors.protocol import Detection, DetectorError
from service.perception.detectors.yolo_decode import decode, letterbox


class YoloOnnxDetector:
    """A YOLOv5 / YOLOv8 ONNX model. Setup raises DetectorError; ``detect`` never raises for
    image content (a bad image or an output of the wrong shape gives no detections, see
    ``last_error``)."""

    def __init__(
        self,
        model_path: str | Path,
        input_size_px: int = 640,
        conf: float = 0.25,
        iou: float = 0.45,
        class_id: int | None = None,
        layout: str = "auto",
    ) -> None:
        path = Path(model_path)
        if not path.is_file():
            raise DetectorError(f"YOLO model: expected an ONNX file, {str(path)!r} does not exist")
        try:
            self.net = cv2.dnn.readNetFromONNX(str(path))
        except cv2.error as e:
            raise DetectorError(f"YOLO model {path}: OpenCV cannot load it: {e}") from None
        if layout not in ("auto", "v5", "v8"):
            raise DetectorError(f"YOLO layout must be auto, v5 or v8, got {layout!r}")
        self.input_size_px, self.conf, self.iou = int(input_size_px), float(conf), float(iou)
        self.class_id, self.layout = class_id, layout
        self.last_error = ""

    def detect(self, color: np.ndarray) -> list[Detection]:
        if not isinstance(color, np.ndarray) or color.ndim != 3 or color.shape[2] != 3:
            self.last_error = "expected an (H, W, 3) image"
            return []
        img, lb = letterbox(color, self.input_size_px)
        blob = cv2.dnn.blobFromImage(img, scalefactor=1.0 / 255.0, swapRB=False)
        try:
            self.net.setInput(blob)
            out = self.net.forward()
            dets = decode(
                out,
                lb,
                (color.shape[1], color.shape[0]),
                self.conf,
                self.iou,
                self.class_id,
                self.layout,
            )
        except (cv2.error, ValueError) as e:
            self.last_error = str(e)
            return []
        self.last_error = ""
        return dets
