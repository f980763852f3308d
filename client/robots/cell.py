"""The cell file: one YAML per robot cell, validated by pydantic (docs/design.md §10).

A cell ties an arm, a hand and a camera together with the transforms between them::

    name: ur5-lab
    arm: {kind: ur5, address: 192.168.1.10, workspace: {min: [...], max: [...]},
          home: ..., drop: ...}
    hand: {kind: inspire, transport: serial, address: /dev/ttyUSB0}
    camera: {kind: realsense, serial: "123456789", mount: stand}
    transforms:
      camera_to_base: {xyz: [...], quat: [x, y, z, w]}   # mount: stand (eye-to-hand)
      camera_to_flange: ...                               # mount: wrist (eye-in-hand)
      flange_to_hand: {xyz: [0, 0, 0], rpy: [0, 0, -1.5708]}
    safety: {table_z: 0.0, clearance: 0.005, ...}

Poses are ``{xyz: [m], rpy: [rad]}`` (URDF roll-pitch-yaw), ``{xyz, quat: [x, y, z, w]}`` or
``{matrix: 4×4}``; every pose is base-frame unless its name says otherwise. ``flange_to_hand``
is the only place the hand's offset from the flange lives: it becomes the arm's TCP.

``load_cell(spec)`` takes a path or a shipped name (``sim``, ``ur5-example``,
``flexiv-example``); ``connect_cell(config)`` opens the devices (the simulated ones come from
``multigrasp.sim.cell``, so this module never imports MuJoCo).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from scipy.spatial.transform import Rotation

from .errors import RobotError

__all__ = ["Cell", "CellConfig", "PoseSpec", "connect_cell", "load_cell", "shipped_cells"]

CELLS_DIR = Path(__file__).resolve().parent / "cells"


class PoseSpec(BaseModel):
    """A rigid transform: ``xyz`` (m) with ``rpy`` (rad) or ``quat`` ([x, y, z, w]), or
    ``matrix`` (4×4)."""

    model_config = ConfigDict(extra="forbid")

    xyz: list[float] | None = None
    rpy: list[float] | None = None
    quat: list[float] | None = None
    matrix: list[list[float]] | None = None

    @model_validator(mode="after")
    def _one_form(self) -> PoseSpec:
        if self.matrix is not None:
            if any(v is not None for v in (self.xyz, self.rpy, self.quat)):
                raise ValueError("give either matrix or xyz + rpy/quat, not both")
            M = np.asarray(self.matrix, float)
            if M.shape != (4, 4) or not np.allclose(M[3], [0, 0, 0, 1]):
                raise ValueError("matrix must be 4×4 with last row [0, 0, 0, 1]")
            R = M[:3, :3]
            if not np.allclose(R.T @ R, np.eye(3), atol=1e-4) or np.linalg.det(R) <= 0:
                raise ValueError("matrix: the rotation block is not a rotation")
            return self
        if self.xyz is None or len(self.xyz) != 3:
            raise ValueError("xyz must be 3 numbers (m)")
        if self.rpy is not None and self.quat is not None:
            raise ValueError("give rpy or quat, not both")
        if self.rpy is not None and len(self.rpy) != 3:
            raise ValueError("rpy must be 3 angles (rad)")
        if self.quat is not None and (len(self.quat) != 4 or np.linalg.norm(self.quat) < 1e-6):
            raise ValueError("quat must be 4 numbers [x, y, z, w], not all zero")
        return self

    def matrix4(self) -> np.ndarray:
        """(4, 4) float64."""
        if self.matrix is not None:
            return np.asarray(self.matrix, np.float64)
        T = np.eye(4)
        if self.quat is not None:
            T[:3, :3] = Rotation.from_quat(self.quat).as_matrix()
        elif self.rpy is not None:
            T[:3, :3] = Rotation.from_euler("xyz", self.rpy).as_matrix()
        T[:3, 3] = self.xyz
        return T

    @classmethod
    def of(cls, T: np.ndarray) -> PoseSpec:
        T = np.asarray(T, np.float64)
        q = Rotation.from_matrix(T[:3, :3]).as_quat()
        return cls(xyz=[round(float(v), 6) for v in T[:3, 3]],
                   quat=[round(float(v), 8) for v in q])  # fmt: skip


class Box(BaseModel):
    model_config = ConfigDict(extra="forbid")

    min: list[float] = Field(min_length=3, max_length=3)
    max: list[float] = Field(min_length=3, max_length=3)

    @model_validator(mode="after")
    def _ordered(self) -> Box:
        if not all(a < b for a, b in zip(self.min, self.max, strict=True)):
            raise ValueError(f"workspace min {self.min} must be below max {self.max} on every axis")
        return self


class ServoConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    speed: float = Field(0.5, gt=0)
    acceleration: float = Field(0.5, gt=0)
    time: float = Field(0.008, gt=0, le=0.1, description="loop period (s)")
    lookahead: float = Field(0.1, ge=0.03, le=0.2)
    gain: float = Field(300.0, ge=100, le=2000)


class Payload(BaseModel):
    model_config = ConfigDict(extra="forbid")

    mass: float = Field(gt=0, le=20, description="kg: the hand plus its adapter")
    cog: list[float] = Field([0.0, 0.0, 0.05], min_length=3, max_length=3, description="m")


class ArmConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    kind: Literal["ur5", "ur5e", "flexiv", "sim"]
    model: Literal["ur5", "ur5e", "rizon4"] | None = Field(
        None, description="kinematics (default: ur5 / ur5e / rizon4 by kind; sim: ur5)"
    )
    address: str = Field("", description="UR: controller IP; Flexiv: serial number")
    workspace: Box
    speed: float = Field(0.25, gt=0, le=1.0, description="free-space TCP speed (m/s)")
    acceleration: float = Field(0.8, gt=0, le=3.0, description="m/s²")
    approach_speed: float = Field(0.1, gt=0, le=0.5, description="m/s along the grasp axis")
    lift_speed: float = Field(0.2, gt=0, le=0.5)
    speed_scale: float = Field(1.0, gt=0, le=1.0, description="speed slider (0..1)")
    payload: Payload | None = None
    home: PoseSpec
    drop: PoseSpec
    servo: ServoConfig = ServoConfig()

    @property
    def kinematics(self) -> str:
        return (
            self.model
            or {"ur5": "ur5", "ur5e": "ur5e", "flexiv": "rizon4", "sim": "ur5"}[self.kind]
        )


class HandConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    kind: Literal["inspire", "sim"]
    transport: Literal["serial", "modbus", "sim"] = "serial"
    address: str = Field("", description="serial port or Modbus host")
    baudrate: int = 115200
    port: int = Field(6000, description="Modbus TCP port")
    hand_id: int = Field(1, ge=0, le=254)
    profile: str = Field("inspire", description="the service's hand profile")
    force_limit: int = Field(500, ge=0, le=1000, description="FORCE_SET while closing (units)")
    close_speed: int = Field(1000, ge=1, le=1000, description="speed of the slowest actuator")


class CameraConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    kind: Literal["realsense", "sim"]
    serial: str | None = None
    stream: list[int] = Field([640, 480, 30], min_length=3, max_length=3)
    mount: Literal["stand", "wrist"] = "stand"


class Transforms(BaseModel):
    model_config = ConfigDict(extra="forbid")

    camera_to_base: PoseSpec | None = None
    camera_to_flange: PoseSpec | None = None
    flange_to_hand: PoseSpec = PoseSpec(xyz=[0.0, 0.0, 0.0], rpy=[0.0, 0.0, 0.0])


class Safety(BaseModel):
    model_config = ConfigDict(extra="forbid")

    table_z: float = Field(0.0, description="table top height in the base frame (m)")
    clearance: float = Field(0.005, ge=0, description="posed hand above the table (m)")
    step_timeout: float = Field(15.0, gt=0, description="s per motion / hand step")
    close_timeout: float = Field(3.0, gt=0, description="s for the fingers to stop")
    lift_height: float = Field(0.2, gt=0, le=0.5, description="m above the grasp")
    confirm: bool = Field(True, description="ask before the first motion (--yes skips)")


class SimConfig(BaseModel):
    """Only for ``arm.kind: sim``: where the arm's base stands in the simulated world."""

    model_config = ConfigDict(extra="forbid")

    base_in_world: PoseSpec = PoseSpec(xyz=[0.0, 0.0, 0.0], rpy=[0.0, 0.0, 0.0])
    reach: float = Field(0.85, gt=0, description="m from the shoulder (UR5: 0.85)")
    max_speed: float = Field(1.0, gt=0, description="TCP speed limit (m/s)")


class CellConfig(BaseModel):
    """A validated cell file."""

    model_config = ConfigDict(extra="forbid")

    name: str
    description: str = ""
    arm: ArmConfig
    hand: HandConfig
    camera: CameraConfig
    transforms: Transforms
    safety: Safety = Safety()
    sim: SimConfig | None = None
    source: str | None = Field(None, exclude=True, description="the file it came from")

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("name must not be empty")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> CellConfig:
        t, cam = self.transforms, self.camera
        if cam.mount == "stand" and t.camera_to_base is None:
            raise ValueError("camera.mount stand needs transforms.camera_to_base (calibrate it)")
        if cam.mount == "wrist" and t.camera_to_flange is None:
            raise ValueError("camera.mount wrist needs transforms.camera_to_flange")
        simulated = [self.arm.kind == "sim", self.hand.kind == "sim", cam.kind == "sim"]
        if any(simulated) and not all(simulated):
            raise ValueError("a simulated cell simulates arm, hand and camera together")
        if all(simulated) and self.sim is None:
            self.sim = SimConfig()
        return self

    @property
    def simulated(self) -> bool:
        return self.arm.kind == "sim"

    def flange_to_hand(self) -> np.ndarray:
        return self.transforms.flange_to_hand.matrix4()

    def camera_pose(self, flange_pose: np.ndarray | None = None) -> np.ndarray:
        """(4, 4) camera → base: fixed (stand) or through the flange pose (wrist)."""
        t = self.transforms
        if self.camera.mount == "stand":
            return t.camera_to_base.matrix4()
        if flange_pose is None:
            raise ValueError("a wrist camera's pose needs the arm's flange pose")
        return np.asarray(flange_pose, np.float64) @ t.camera_to_flange.matrix4()

    def camera_pose_now(self, arm: Any) -> np.ndarray:
        """(4, 4) camera → base where the camera is now: fixed, or through ``arm``'s flange
        pose (``arm.flange_pose()``, read only for a wrist camera)."""
        return self.camera_pose(arm.flange_pose() if self.camera.mount == "wrist" else None)

    def workspace(self):
        from .base import Workspace

        w = self.arm.workspace
        return Workspace(tuple(w.min), tuple(w.max), self.safety.table_z, self.safety.clearance)

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.model_dump(mode="json", exclude_none=True), sort_keys=False)


def shipped_cells() -> list[str]:
    return sorted(p.stem for p in CELLS_DIR.glob("*.yaml"))


def load_cell(spec: str | Path) -> CellConfig:
    """A cell file by path or shipped name; ``RobotError`` says what is wrong with it."""
    path = Path(spec)
    if not path.suffix and not path.is_file():
        path = CELLS_DIR / f"{spec}.yaml"
        if not path.exists():
            raise RobotError(
                f"no cell file {spec!r}: give a path or one of {', '.join(shipped_cells())}"
            )
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise RobotError(f"cannot read the cell file {path}: {exc}") from exc
    try:
        cfg = CellConfig.model_validate(data)
    except ValidationError as exc:
        raise RobotError(f"invalid cell file {path}:\n{exc}") from exc
    cfg.source = str(path)
    return cfg


@dataclass
class Cell:
    """The opened devices of a cell plus its clock (real time, or the simulator's)."""

    config: CellConfig
    arm: Any
    hand: Any
    camera: Any
    sleep: Any = time.sleep
    clock: Any = time.monotonic
    extras: dict = field(default_factory=dict)

    def close(self) -> None:
        for dev in (self.arm, self.hand, self.camera):
            if dev is not None:
                try:
                    dev.close()
                except Exception:  # closing the rest matters more than this one's error
                    pass


def connect_cell(config: CellConfig, **sim_options) -> Cell:
    """Open the cell's devices (``sim_options`` go to ``multigrasp.sim.cell.SimCell``)."""
    if config.simulated:
        from multigrasp.sim.cell import SimCell  # MuJoCo: imported only for simulated cells

        return SimCell(config, **sim_options).as_cell()
    a, h, c = config.arm, config.hand, config.camera
    ws = (tuple(a.workspace.min), tuple(a.workspace.max))
    tcp = config.flange_to_hand()
    payload = (a.payload.mass, a.payload.cog) if a.payload else None
    arm = hand = camera = None
    try:
        if a.kind in ("ur5", "ur5e"):
            from .ur5 import ServoParams, UR5Arm

            s = a.servo
            arm = UR5Arm(
                a.address,
                ws,
                tcp,
                payload=payload,
                speed_scale=a.speed_scale,
                servo=ServoParams(s.speed, s.acceleration, s.time, s.lookahead, s.gain),
            )
        else:
            from .flexiv import FlexivArm

            arm = FlexivArm(a.address, ws, tcp, payload=payload, speed_scale=a.speed_scale)
        from .inspire import InspireHand

        if h.transport == "modbus":
            hand = InspireHand.modbus(h.address, h.port, hand_id=h.hand_id)
        else:
            hand = InspireHand.serial(h.address, h.baudrate, h.hand_id)
        from .realsense import RealSenseCamera

        camera = RealSenseCamera(c.serial, tuple(c.stream))
    except BaseException:
        Cell(config, arm, hand, camera).close()
        raise
    return Cell(config, arm, hand, camera)
