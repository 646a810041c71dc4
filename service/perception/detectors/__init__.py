"""Cable detectors: a bounding box with a score for the cable in a color image (paper III-B).

- :class:`~service.perception.detectors.protocol.CableDetector`: the protocol, ``detect(color)``.
- :class:`~service.perception.detectors.classical.ClassicalCableDetector`: dark, elongated
  connected components; needs no training data (the default).
- :class:`~service.perception.detectors.yolo_onnx.YoloOnnxDetector`: a user's YOLOv5 / YOLOv8
  ONNX export through OpenCV's DNN module (what the paper trained).

:func:`make_detector` builds the one the configuration names.
"""

from service.perception.config import DetectorConfig
from service.perception.detectors.classical import ClassicalCableDetector
from service.perception.detectors.protocol import CableDetector, Detection, DetectorError


def make_detector(cfg: DetectorConfig) -> CableDetector:
    """The detector of ``cfg.kind`` (raises DetectorError when the YOLO model cannot be loaded)."""
    if cfg.kind == "yolo":
        from service.perception.detectors.yolo_onnx import YoloOnnxDetector

        return YoloOnnxDetector(
            cfg.model_path or "",
            input_size_px=cfg.input_size_px,
            conf=cfg.conf,
            iou=cfg.iou,
            class_id=cfg.class_id,
            layout=cfg.layout,
        )
    return ClassicalCableDetector(cfg)


__all__ = ["CableDetector", "ClassicalCableDetector", "Detection", "DetectorError", "make_detector"]
