"""Publishing detections and frames into a gentrack camera, with the wire crate's QoS."""

import ctypes
import time

import iceoryx2 as iox2

from .wire import Detection, DetectionListHeader, FrameHeader

DETECTION_BUFFER = 256
FRAME_BUFFER = 8
FRAME_ALIGNMENT = 64
MAX_DETECTIONS = 1024


def monotonic_ns() -> int:
    """CLOCK_MONOTONIC in nanoseconds, the clock of every wire timestamp."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class DetectorPublisher:
    """Opens gentrack/<camera>/{detections,frames} and their event services."""

    def __init__(self, camera: str, prefix: str = "gentrack_", max_frame_bytes: int = 1920 * 1080 * 3):
        config = iox2.config.default()
        config.global_cfg.prefix = iox2.FileName.new(prefix)
        self.node = iox2.NodeBuilder.new().config(config).create(iox2.ServiceType.Ipc)
        name = lambda topic: iox2.ServiceName.new(f"gentrack/{camera}/{topic}")  # noqa: E731
        self.det_service = (
            self.node.service_builder(name("detections"))
            .publish_subscribe(iox2.Slice[Detection])
            .user_header(DetectionListHeader)
            .enable_safe_overflow(True)
            .subscriber_max_buffer_size(DETECTION_BUFFER)
            .history_size(0)
            .max_publishers(4)
            .max_subscribers(8)
            .open_or_create()
        )
        self.frame_service = (
            self.node.service_builder(name("frames"))
            .publish_subscribe(iox2.Slice[ctypes.c_uint8])
            .user_header(FrameHeader)
            .payload_alignment(iox2.Alignment.new(FRAME_ALIGNMENT))
            .enable_safe_overflow(True)
            .subscriber_max_buffer_size(FRAME_BUFFER)
            .subscriber_max_borrowed_samples(FRAME_BUFFER + 2)
            .history_size(0)
            .max_publishers(4)
            .max_subscribers(8)
            .open_or_create()
        )
        event = lambda topic: (  # noqa: E731
            self.node.service_builder(name(topic)).event().max_notifiers(8).max_listeners(16).open_or_create()
        )
        self.det_notifier = event("detections").notifier_builder().create()
        self.frame_notifier = event("frames").notifier_builder().create()
        self.det_pub = (
            self.det_service.publisher_builder()
            .initial_max_slice_len(MAX_DETECTIONS)
            .allocation_strategy(iox2.AllocationStrategy.PowerOfTwo)
            .create()
        )
        self.frame_pub = (
            self.frame_service.publisher_builder()
            .initial_max_slice_len(max_frame_bytes)
            .allocation_strategy(iox2.AllocationStrategy.PowerOfTwo)
            .create()
        )

    def daemon_connected(self) -> bool:
        """True once gentrackd subscribes to the detections."""
        return self.det_service.dynamic_config.number_of_subscribers > 0

    def publish_frame(self, frame_id: int, pixels, width: int, height: int, stride: int, pixel_format: int) -> int:
        """Copies `pixels` (bytes-like, stride * height bytes) into a loaned shared-memory
        sample and sends it; returns the capture stamp taken once the frame is in place."""
        data = memoryview(pixels).cast("B")
        sample = self.frame_pub.loan_slice_uninit(len(data))
        ctypes.memmove(sample.payload().data_ptr, (ctypes.c_char * len(data)).from_buffer_copy(data), len(data))
        capture_ns = monotonic_ns()
        h = sample.user_header().contents
        h.frame_id, h.capture_ns, h.width, h.height, h.stride, h.pixel_format = (
            frame_id, capture_ns, width, height, stride, pixel_format,
        )
        sample.assume_init().send()
        self.frame_notifier.notify()
        return capture_ns

    def publish_detections(self, frame_id: int, capture_ns: int, boxes, image_size=(0, 0)) -> None:
        """Sends one list: `boxes` is a sequence of (x, y, w, h, score, class_id), top-left
        boxes in pixels. Send one list per frame, an empty one when nothing was detected."""
        boxes = list(boxes)[:MAX_DETECTIONS]
        sample = self.det_pub.loan_slice_uninit(len(boxes))
        payload = sample.payload()
        for i, (x, y, w, h, score, cls) in enumerate(boxes):
            d = payload[i]  # a view into shared memory
            d.x, d.y, d.w, d.h = float(x), float(y), float(w), float(h)
            d.score, d.class_id, d._pad = float(score), int(cls), 0
        hd = sample.user_header().contents
        hd.frame_id, hd.capture_ns = frame_id, capture_ns
        hd.image_width, hd.image_height = image_size
        sample.assume_init().send()
        self.det_notifier.notify()
