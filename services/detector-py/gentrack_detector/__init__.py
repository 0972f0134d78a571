"""Python detector adapter for gentrack: publishes frames and detections to gentrackd over
iceoryx2 (PyPI wheel ``iceoryx2==0.10.0``) with ctypes types that mirror the Rust wire crate."""

from .wire import (  # noqa: F401
    Detection,
    DetectionListHeader,
    FrameHeader,
    PIXEL_BGR8,
    PIXEL_GRAY8,
    PIXEL_RGB8,
)
from .publisher import DetectorPublisher, monotonic_ns  # noqa: F401
