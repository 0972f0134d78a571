"""ctypes mirrors of the gentrack wire types (services/wire/README.md). Same field order, same
sizes, same type names: iceoryx2 refuses a peer whose type names differ."""

import ctypes
import json
import sys

PIXEL_GRAY8, PIXEL_RGB8, PIXEL_BGR8 = 1, 2, 3


class DetectionListHeader(ctypes.Structure):
    """User header of gentrack/<camera>/detections (24 bytes)."""

    _fields_ = [
        ("frame_id", ctypes.c_uint64),
        ("capture_ns", ctypes.c_uint64),
        ("image_width", ctypes.c_uint32),
        ("image_height", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "gentrack.DetectionListHeader.v1"


class Detection(ctypes.Structure):
    """One detection: top-left box in pixels, score in [0, 1], class id (48 bytes)."""

    _fields_ = [
        ("x", ctypes.c_double),
        ("y", ctypes.c_double),
        ("w", ctypes.c_double),
        ("h", ctypes.c_double),
        ("score", ctypes.c_double),
        ("class_id", ctypes.c_int32),
        ("_pad", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "gentrack.Detection.v1"


class FrameHeader(ctypes.Structure):
    """User header of gentrack/<camera>/frames (32 bytes); the payload is stride * height bytes."""

    _fields_ = [
        ("frame_id", ctypes.c_uint64),
        ("capture_ns", ctypes.c_uint64),
        ("width", ctypes.c_uint32),
        ("height", ctypes.c_uint32),
        ("stride", ctypes.c_uint32),
        ("pixel_format", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "gentrack.FrameHeader.v1"


def layout() -> dict:
    """Name, size and alignment of every mirrored type, for comparison with the Rust side."""
    return {
        t.type_name(): [ctypes.sizeof(t), ctypes.alignment(t)]
        for t in (DetectionListHeader, Detection, FrameHeader)
    }


if __name__ == "__main__":
    json.dump(layout(), sys.stdout)
    print()
