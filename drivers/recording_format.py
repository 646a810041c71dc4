"""What kind of RealSense recording a file is, read from its first bytes, before librealsense.

librealsense picks its reader by the file's content, not its name, and reports a file it cannot
read as "Failed to create ros reader: Error reading from file: wanted 4 bytes, read 0 bytes".
This says instead what came and what is expected:

- ``ros1-bag``: ROS 1 bag v2.0 (starts with ``#ROSBAG V2.0``), what the RealSense Viewer and
  librealsense up to 2.54 (at least) record; pyrealsense2 2.54 and 2.59 both play it (measured).
  The bag header's ``index_pos`` must point inside the file: a recording that was cut short (the
  recorder killed, the disk full) has no index and does not play.
- ``rosbag2-db3``: ROS 2 rosbag2 SQLite (starts with ``SQLite format 3``), what librealsense 2.59
  records; 2.59 plays it, 2.54 does not (measured).
"""

from __future__ import annotations

import struct
from pathlib import Path

ROS1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
MCAP_MAGIC = b"\x89MCAP0\r\n"
EXPECTED = "a ROS 1 .bag (starts with '#ROSBAG V2.0') or a ROS 2 .db3 (SQLite)"


def recording_format(path: str | Path) -> str:
    """``"ros1-bag"`` or ``"rosbag2-db3"``; ValueError saying what the file is otherwise."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(
            f"recording {path} is a directory; expected {EXPECTED} file "
            "(of a `ros2 bag record` directory, give the .db3 file inside)"
        )
    if not path.is_file():
        raise ValueError(f"recording {path} not found (expected {EXPECTED})")
    with path.open("rb") as f:
        head = f.read(4096)
    if head.startswith(ROS1_MAGIC):
        _check_ros1_index(path, head)
        return "ros1-bag"
    if head.startswith(SQLITE_MAGIC):
        return "rosbag2-db3"
    raise ValueError(f"recording {path}: expected {EXPECTED}, got {_what(head)}")


def _what(head: bytes) -> str:
    if not head:
        return "an empty file"
    if head.startswith(b"#ROSBAG V"):
        version = head.split(b"\n", 1)[0].decode("ascii", "replace")
        return f"'{version}' (an old ROS bag version librealsense does not read)"
    if head.startswith(MCAP_MAGIC):
        return "an MCAP file (librealsense does not read MCAP; record with the SQLite storage)"
    return f"first bytes {head[:16]!r}"


def _check_ros1_index(path: Path, head: bytes) -> None:
    """The bag header record (op 0x03) right after the magic line has ``index_pos``, where the
    index (connection and chunk info) starts; the recorder writes it when it closes the file."""
    fields = _record_header(head, len(ROS1_MAGIC))
    if fields is None or fields.get("op") != b"\x03" or len(fields.get("index_pos", b"")) != 8:
        raise ValueError(
            f"recording {path}: expected the bag header record after '#ROSBAG V2.0', "
            "got a damaged header"
        )
    index_pos = struct.unpack("<Q", fields["index_pos"])[0]
    size = path.stat().st_size
    if index_pos == 0 or index_pos >= size:
        raise ValueError(
            f"recording {path} is incomplete: its index is at byte {index_pos}, the file has "
            f"{size} bytes (a recording that was cut short; `rosbag reindex` can repair it)"
        )


def _record_header(data: bytes, offset: int) -> dict[str, bytes] | None:
    """The fields of the ROS bag record header at ``offset``: 4-byte length, then fields, each
    a 4-byte length and ``name=value``; None when ``data`` is too short or malformed."""
    if len(data) < offset + 4:
        return None
    (length,) = struct.unpack_from("<I", data, offset)
    header, fields, i = data[offset + 4 : offset + 4 + length], {}, 0
    if len(header) != length:
        return None
    while i + 4 <= length:
        (n,) = struct.unpack_from("<I", header, i)
        name, sep, value = header[i + 4 : i + 4 + n].partition(b"=")
        if not sep:
            return None
        fields[name.decode("ascii", "replace")] = value
        i += 4 + n
    return fields
