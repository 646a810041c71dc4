"""drivers/recording_format: which recordings librealsense can read, told before it tries.

The ROS 1 bag files are built here byte by byte from the format's specification (a version
line, then a bag header record: 4-byte header length, ``name=value`` fields each with a 4-byte
length, 4-byte data length, padding), independently of the module's parser; the committed
fixture (recorded by pyrealsense2 2.54) is a real one.
"""

from __future__ import annotations

import json
import sqlite3
import struct
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from drivers.config import CameraConfig, RealSenseConfig
from drivers.protocol import DriverError
from drivers.recording_format import recording_format
from service.clock import MonotonicClock

FIXTURE = Path(__file__).parent / "data" / "synthetic_106x60.bag"


def ros1_bag(path: Path, index_pos: int, total_bytes: int) -> Path:
    fields = [b"op=\x03", b"index_pos=" + struct.pack("<Q", index_pos), b"conn_count=\x01\0\0\0"]
    header = b"".join(struct.pack("<I", len(f)) + f for f in fields)
    record = struct.pack("<I", len(header)) + header + struct.pack("<I", 4) + b"    "
    data = b"#ROSBAG V2.0\n" + record
    path.write_bytes(data + b"\0" * (total_bytes - len(data)))
    return path


def test_a_real_recording_of_each_format(tmp_path: Path) -> None:
    assert recording_format(FIXTURE) == "ros1-bag"
    db3 = tmp_path / "rec.db3"
    with sqlite3.connect(db3) as db:
        db.execute("CREATE TABLE topics (id INTEGER PRIMARY KEY, name TEXT)")
    assert recording_format(db3) == "rosbag2-db3"
    # the content decides, as in librealsense: a renamed .bag is still a ROS 1 bag
    renamed = tmp_path / "rec.mp4"
    renamed.write_bytes(FIXTURE.read_bytes())
    assert recording_format(renamed) == "ros1-bag"


def test_an_indexed_bag_passes_and_a_cut_one_is_named(tmp_path: Path) -> None:
    assert recording_format(ros1_bag(tmp_path / "ok.bag", 4000, 4096)) == "ros1-bag"
    with pytest.raises(ValueError, match=r"incomplete: its index is at byte 9000, the file has "):
        recording_format(ros1_bag(tmp_path / "cut.bag", 9000, 4096))
    with pytest.raises(ValueError, match=r"incomplete: its index is at byte 0"):
        recording_format(ros1_bag(tmp_path / "open.bag", 0, 4096))
    damaged = tmp_path / "damaged.bag"
    damaged.write_bytes(b"#ROSBAG V2.0\n\xff\xff")
    with pytest.raises(ValueError, match="damaged header"):
        recording_format(damaged)


@pytest.mark.parametrize(
    ("content", "says"),
    [
        (b"", "an empty file"),
        (b"#ROSBAG V1.2\n...", "'#ROSBAG V1.2' \\(an old ROS bag version"),
        (b"\x89MCAP0\r\n\x01\x02", "an MCAP file"),
        (b"\x1a\x45\xdf\xa3 matroska", r"first bytes b'\\x1aE\\xdf\\xa3 matroska'"),
    ],
)
def test_what_is_not_a_recording_says_what_came(tmp_path: Path, content: bytes, says) -> None:
    path = tmp_path / "x.bag"
    path.write_bytes(content)
    expected = r"expected a ROS 1 \.bag .* or a ROS 2 \.db3 .*, got "
    with pytest.raises(ValueError, match=expected + says):
        recording_format(path)


def test_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="nope.bag not found"):
        recording_format(tmp_path / "nope.bag")
    with pytest.raises(ValueError, match="is a directory; .*give the .db3 file inside"):
        recording_format(tmp_path)


def test_the_configuration_refuses_a_file_that_is_not_a_recording(tmp_path: Path) -> None:
    ext = tmp_path / "head.json"
    ext.write_text(json.dumps({"parent": "world", "T_parent_camera": np.eye(4).tolist()}))
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"PK\x03\x04 a zip")
    with pytest.raises(ValidationError, match=r"bag: recording .*junk.bag: expected a ROS 1"):
        CameraConfig(driver="realsense", realsense={"bag": str(junk), "extrinsics": str(ext)})
    CameraConfig(driver="realsense", realsense={"bag": str(FIXTURE), "extrinsics": str(ext)})


class _OldSdk:
    """pyrealsense2 2.54 as far as the driver sees it opening a .db3: ``pipeline.start`` raises
    what 2.54 raised for a rosbag2 file (measured: /tmp/rs254, pyrealsense2 2.54.2.5684)."""

    class config:
        def enable_device_from_file(self, path: str, repeat_playback: bool) -> None:
            self.path = path

        def enable_stream(self, *args) -> None:
            pass

    class pipeline:
        def start(self, config) -> None:
            raise RuntimeError(
                f'Failed to resolve request. Request to enable_device_from_file("{config.path}") '
                "was invalid, Reason: Failed to create ros reader: Error reading version line"
            )

    class stream:
        depth, color = 1, 2


async def test_an_sdk_that_cannot_play_a_db3_is_named(tmp_path: Path, monkeypatch) -> None:
    import drivers.realsense as realsense

    db3 = tmp_path / "rec.db3"
    with sqlite3.connect(db3) as db:
        db.execute("CREATE TABLE topics (id INTEGER PRIMARY KEY, name TEXT)")
    ext = tmp_path / "head.json"
    ext.write_text(json.dumps({"parent": "world", "T_parent_camera": np.eye(4).tolist()}))
    monkeypatch.setattr(realsense, "import_pyrealsense2", lambda: _OldSdk)
    monkeypatch.setattr(realsense, "sdk_version", lambda: "2.54.2.5684")
    cfg = RealSenseConfig(bag=str(db3), extrinsics=str(ext))
    cam = realsense.RealSenseCamera("head", cfg, MonotonicClock())
    with pytest.raises(DriverError) as e:
        async with cam:
            pass
    assert "pyrealsense2 2.54.2.5684 cannot play" in str(e.value)
    assert "(rosbag2-db3): Failed to resolve request" in str(e.value)
    assert "need a pyrealsense2 that records .db3" in str(e.value)
