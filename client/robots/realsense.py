"""Intel RealSense D415 / D435 depth camera over pyrealsense2 (librealsense 2.5x).

``capture()`` returns a ``Frame``: the points from the SDK's own deprojection
(``rs.pointcloud``, which applies the device's depth units) in metres in the **depth optical
frame**, after the SDK's spatial / temporal / hole-filling filters; each point's colour sampled
through the SDK's texture coordinates; the colour image; both streams' intrinsics; and the
depth → colour extrinsics (calibration detects the board in the colour image, so it needs them).

The L515 (lidar) was dropped from librealsense after 2.54: an L515 cell pins
``pyrealsense2==2.54.2`` (wheels up to CPython 3.11) and the same class works (see
docs/robots.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Frame
from .errors import ConnectionError, require

__all__ = ["RealSenseCamera"]


def _K(intr: Any) -> np.ndarray:
    return np.array([[intr.fx, 0.0, intr.ppx], [0.0, intr.fy, intr.ppy], [0.0, 0.0, 1.0]])


def _extrinsics(ext: Any) -> np.ndarray:
    """(4, 4) from an ``rs.extrinsics`` (rotation column-major, translation m)."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(ext.rotation, np.float64).reshape(3, 3).T
    T[:3, 3] = np.asarray(ext.translation, np.float64)
    return T


class RealSenseCamera:
    """A RealSense camera streaming depth (z16) and colour (rgb8).

    Args:
        serial: the device's serial number (None: the first one found).
        stream: (width, height, fps) of both streams (the D415's 640×480 @ 30 by default).
        filters: apply the SDK's spatial, temporal and hole-filling filters.
        timeout_ms: how long ``capture`` waits for a frame.
        warmup: frames dropped at start (auto-exposure settles).
    """

    def __init__(
        self,
        serial: str | None = None,
        stream: tuple[int, int, int] = (640, 480, 30),
        *,
        filters: bool = True,
        timeout_ms: int = 2000,
        warmup: int = 15,
    ):
        self.rs = rs = require(
            "pyrealsense2", "pyrealsense2", hint="an L515 needs pyrealsense2==2.54.2"
        )
        w, h, fps = (int(v) for v in stream)
        self.serial, self.timeout_ms = serial, int(timeout_ms)
        self.pipeline = rs.pipeline()
        cfg = rs.config()
        if serial:
            cfg.enable_device(str(serial))
        cfg.enable_stream(rs.stream.depth, w, h, rs.format.z16, fps)
        cfg.enable_stream(rs.stream.color, w, h, rs.format.rgb8, fps)
        try:
            self.profile = self.pipeline.start(cfg)
        except RuntimeError as exc:
            raise ConnectionError(
                f"RealSense {serial or '(any)'}: {exc}. Check the USB 3 cable and port "
                "(rs-enumerate-devices), the serial number, and that no other program holds it"
            ) from exc
        sensor = self.profile.get_device().first_depth_sensor()
        self.depth_scale = float(sensor.get_depth_scale())  # m per depth unit (the SDK's)
        self.filters = (
            [rs.spatial_filter(), rs.temporal_filter(), rs.hole_filling_filter()] if filters else []
        )
        self.pc = rs.pointcloud()
        for _ in range(int(warmup)):
            self.pipeline.wait_for_frames(self.timeout_ms)

    def capture(self) -> Frame:
        """One frame (see the module docstring); raises ConnectionError on a timeout."""
        try:
            frames = self.pipeline.wait_for_frames(self.timeout_ms)
        except RuntimeError as exc:
            raise ConnectionError(
                f"RealSense {self.serial or ''}: no frame in {self.timeout_ms} ms ({exc}); check "
                "the USB cable (USB 3) and power"
            ) from exc
        depth, color = frames.get_depth_frame(), frames.get_color_frame()
        for f in self.filters:
            depth = f.process(depth)
        depth = depth.as_depth_frame()
        self.pc.map_to(color)
        cloud = self.pc.calculate(depth)
        xyz = np.asanyarray(cloud.get_vertices()).view(np.float32).reshape(-1, 3)
        uv = np.asanyarray(cloud.get_texture_coordinates()).view(np.float32).reshape(-1, 2)
        keep = xyz[:, 2] > 0  # no return: (0, 0, 0)
        image = np.asanyarray(color.get_data()).copy()
        h, w = image.shape[:2]
        u = np.clip((uv[keep, 0] * w).astype(int), 0, w - 1)
        v = np.clip((uv[keep, 1] * h).astype(int), 0, h - 1)
        dprof = depth.get_profile().as_video_stream_profile()
        cprof = color.get_profile().as_video_stream_profile()
        cintr = cprof.get_intrinsics()
        return Frame(
            points=np.ascontiguousarray(xyz[keep], np.float32),
            colors=(image[v, u].astype(np.float32) / 255.0),
            color_image=image,
            depth_intrinsics=_K(dprof.get_intrinsics()),
            color_intrinsics=_K(cintr),
            depth_to_color=_extrinsics(dprof.get_extrinsics_to(cprof)),
            distortion=np.asarray(cintr.coeffs, np.float64),
            timestamp=float(frames.get_timestamp()) / 1000.0,
        )

    def state(self) -> dict:
        dev = self.profile.get_device()
        info = self.rs.camera_info
        return {
            "name": dev.get_info(info.name),
            "serial": dev.get_info(info.serial_number),
            "firmware": dev.get_info(info.firmware_version),
            "depth_scale_m": self.depth_scale,
        }

    def close(self) -> None:
        self.pipeline.stop()

    def __enter__(self) -> RealSenseCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
