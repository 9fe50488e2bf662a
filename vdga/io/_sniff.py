"""Telling a recording's format from its magic bytes (and naming what a non-recording is)."""

from __future__ import annotations

from pathlib import Path

from vdga._errors import RecordingError

__all__ = ["sniff_format"]

_MAGIC_ROS1 = b"#ROSBAG V2.0"
_MAGIC_MCAP = b"\x89MCAP0\r\n"
_MAGIC_SQLITE = b"SQLite format 3\x00"
_EXPECTED = "expected a ROS1 .bag, a ROS2 bag folder (sqlite3 or mcap) or a .mcap file"
_KNOWN_OTHER = {
    b"\x89PNG": "a PNG image",
    b"\xff\xd8\xff": "a JPEG image",
    b"PK\x03\x04": "a zip archive",
    b"\x1f\x8b": "a gzip archive",
    b"%PDF": "a PDF document",
    b"\x93NUMPY": "a numpy .npy file",
}


def sniff_format(path: str | Path) -> str:
    """The recording format at ``path``: ``"ros1"``, ``"mcap"``, ``"ros2"`` (folder) or ``"db3"``.

    Raises
    ------
    RecordingError
        If the path is missing, empty or not a recording (names what it looks like).
    """
    path = Path(path)
    if not path.exists():
        raise RecordingError(path, f"no such file or folder; {_EXPECTED}")
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise RecordingError(
                path, f"folder has no metadata.yaml, so it is not a ROS2 bag; {_EXPECTED}"
            )
        return "ros2"
    try:
        with path.open("rb") as f:
            head = f.read(16)
    except OSError as exc:
        raise RecordingError(path, f"cannot read: {exc.strerror}") from None
    if not head:
        raise RecordingError(path, f"file is empty; {_EXPECTED}")
    suffix = path.suffix.lower()
    for magic, fmt, want in (
        (_MAGIC_ROS1, "ros1", ".bag"),
        (_MAGIC_MCAP, "mcap", ".mcap"),
        (_MAGIC_SQLITE, "db3", ".db3"),
    ):
        if head.startswith(magic):
            if suffix != want:
                raise RecordingError(
                    path,
                    f"file content is {fmt} but its name ends in {suffix!r}; rename it to *{want}",
                )
            return fmt
    what = next((v for k, v in _KNOWN_OTHER.items() if head.startswith(k)), None)
    if what is None:
        what = (
            "a text file"
            if all(32 <= b < 127 or b in (9, 10, 13) for b in head)
            else "not a recording"
        )
    if suffix in (".bag", ".mcap", ".db3"):
        raise RecordingError(
            path,
            f"file is named *{suffix} but its content is {what} (bad magic bytes); {_EXPECTED}",
        )
    raise RecordingError(path, f"file is {what} (suffix {suffix!r}); {_EXPECTED}")
