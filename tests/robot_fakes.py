"""Faithful fakes of the robot cell's devices for the tests (no hardware, no network).

* ``FakeInspireSerial``: an Inspire RH56 on a pty (``os.openpty``): parses request frames,
  checks their head, length and checksum, keeps the register map, moves its fingers toward
  ANGLE_SET at SPEED_SET, reports ANGLE_ACT / STATUS, and answers in the reply framing. It can
  corrupt the checksum of its next replies or fall silent.
* ``inspire_modbus_server``: a Modbus TCP server on loopback (MBAP framing, function codes 3
  and 16) with the hand's holding registers; writes to ANGLE_SET move ANGLE_ACT. The client
  under test is the real pymodbus one.
* ``FakeRTDE`` / ``FakeFlexiv``: call-recording stand-ins of ur_rtde and flexivrdk 2.x with the
  real method names and signatures (the UR names are checked against the installed ur_rtde).
"""

from __future__ import annotations

import os
import struct
import threading
import time
import tty
from types import SimpleNamespace

import numpy as np

from multigrasp.client.robots import inspire as ins
from multigrasp.client.robots.base import from_quat_pose, from_rotvec_pose, to_quat_pose

# ------------------------------------------------------------------------------- Inspire serial


class FakeInspireSerial:
    """A hand answering on the slave side of a pty; ``port`` is the device path to open."""

    def __init__(self, hand_id: int = 1, speed_units_per_s: float = 5000.0):
        self.master, self.slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(self.slave)
        self.port = os.ttyname(self.slave)
        self.hand_id = hand_id
        self.mem = bytearray(2048)
        self.rate = speed_units_per_s
        self._pos = np.full(6, 1000.0)
        self._put16(ins.ANGLE_SET, [1000] * 6)
        self._put16(ins.SPEED_SET, [1000] * 6)
        self._put16(ins.FORCE_SET, [1000] * 6)
        self.frames: list[bytes] = []  # every valid request received
        self.rejected: list[bytes] = []  # requests with a bad head or checksum
        self.corrupt_next = 0  # replies to send with a wrong checksum
        self.silent = False
        self._t_last = time.monotonic()
        self._stop = False
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _put16(self, addr: int, values) -> None:
        self.mem[addr : addr + 12] = struct.pack("<6h", *[int(v) for v in values])

    def _get16(self, addr: int) -> np.ndarray:
        return np.array(struct.unpack("<6h", bytes(self.mem[addr : addr + 12])), float)

    def _advance(self) -> None:
        """Fingers move toward their targets at SPEED_SET / 1000 × rate units per second."""
        now = time.monotonic()
        dt, self._t_last = now - self._t_last, now
        target = self._get16(ins.ANGLE_SET)
        step = self._get16(ins.SPEED_SET) / 1000.0 * self.rate * dt
        self._pos += np.clip(target - self._pos, -step, step)
        self._put16(ins.ANGLE_ACT, np.rint(self._pos))
        reached = np.abs(target - self._pos) < 1
        closing = target < self._pos
        status = np.where(reached, 2, np.where(closing, 1, 0))
        self.mem[ins.STATUS : ins.STATUS + 6] = bytes(int(s) for s in status)
        self.mem[ins.TEMP : ins.TEMP + 6] = bytes([31, 32, 33, 34, 35, 36])

    def _read(self, n: int) -> bytes:
        buf = b""
        while len(buf) < n and not self._stop:
            buf += os.read(self.master, n - len(buf))
        return buf

    def _serve(self) -> None:
        while not self._stop:
            try:
                if self._read(1) != b"\xeb" or self._read(1) != b"\x90":
                    continue
                hid, ln = self._read(2)
                rest = self._read(ln + 1)
            except OSError:
                return
            body = bytes([hid, ln]) + rest[:-1]
            frame = b"\xeb\x90" + body + rest[-1:]
            if ins.checksum(body) != rest[-1] or ln < 3:
                self.rejected.append(frame)
                continue
            if hid != self.hand_id:
                continue
            self.frames.append(frame)
            cmd, addr = body[2], body[3] | (body[4] << 8)
            data = body[5:]
            self._advance()
            if cmd == ins.CMD_WRITE:
                for i in range(0, len(data), 2):  # -1 leaves an int16 unchanged
                    if addr in (ins.ANGLE_SET, ins.FORCE_SET, ins.SPEED_SET) and \
                            data[i : i + 2] == b"\xff\xff":  # fmt: skip
                        continue
                    self.mem[addr + i : addr + i + 2] = data[i : i + 2]
                reply = ins.reply_frame(hid, cmd, addr, b"\x01")
            elif cmd == ins.CMD_READ:
                reply = ins.reply_frame(hid, cmd, addr, bytes(self.mem[addr : addr + data[0]]))
            else:
                continue
            if self.silent:
                continue
            if self.corrupt_next > 0:
                self.corrupt_next -= 1
                reply = reply[:-1] + bytes([(reply[-1] + 1) & 0xFF])
            os.write(self.master, reply)

    def close(self) -> None:
        self._stop = True
        os.close(self.slave)
        os.close(self.master)


# ------------------------------------------------------------------------------- Inspire Modbus


class _Registers:
    def __init__(self, n: int):
        self.regs = [0] * n

    def getValues(self, address: int, count: int) -> list[int]:  # noqa: N802
        return self.regs[address - 1 : address - 1 + count]


def inspire_modbus_server(port: int):
    """A Modbus TCP server (MBAP framing; function codes 3 read holding registers and 16 write
    multiple registers, exception 2 for bad addresses) with the hand's holding registers on
    127.0.0.1:port; ANGLE_SET writes are mirrored to ANGLE_ACT (the fingers arrive). Returns
    (stop(), the register block: ``getValues(address + 1, count)``)."""
    import socketserver

    block = _Registers(2100)
    r = block.regs
    r[ins.STATUS : ins.STATUS + 3] = [0x0302, 0x0202, 0x0302]  # bytes 2,3 | 2,2 | 2,3
    r[ins.TEMP : ins.TEMP + 3] = [0x2120, 0x2322, 0x2524]

    class Handler(socketserver.BaseRequestHandler):
        def handle(self):
            sock = self.request
            while True:
                head = sock.recv(7)
                if len(head) < 7:
                    return
                tid, _pid, ln, unit = struct.unpack(">HHHB", head)
                pdu = b""
                while len(pdu) < ln - 1:
                    chunk = sock.recv(ln - 1 - len(pdu))
                    if not chunk:
                        return
                    pdu += chunk
                fc = pdu[0]
                if fc == 3:
                    addr, count = struct.unpack(">HH", pdu[1:5])
                    if addr + count > len(r):
                        body = bytes([0x83, 2])
                    else:
                        regs = r[addr : addr + count]
                        body = bytes([3, 2 * count]) + struct.pack(f">{count}H", *regs)
                elif fc == 16:
                    addr, count, _nb = struct.unpack(">HHB", pdu[1:6])
                    vals = struct.unpack(f">{count}H", pdu[6 : 6 + 2 * count])
                    for k, v in enumerate(vals):
                        r[addr + k] = v
                        reg = addr + k
                        if ins.ANGLE_SET <= reg < ins.ANGLE_SET + 6 and v != 0xFFFF:
                            r[ins.ANGLE_ACT + reg - ins.ANGLE_SET] = v
                    body = struct.pack(">BHH", 16, addr, count)
                else:
                    body = bytes([fc | 0x80, 1])
                sock.sendall(struct.pack(">HHHB", tid, 0, len(body) + 1, unit) + body)

    class Server(socketserver.ThreadingTCPServer):
        allow_reuse_address = True
        daemon_threads = True

    srv = Server(("127.0.0.1", port), Handler)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()

    def stop():
        srv.shutdown()
        srv.server_close()

    return stop, block


# ------------------------------------------------------------------------------- ur_rtde


class _Recorder:
    def __init__(self, log):
        self.log = log


class FakeRTDE:
    """ur_rtde's three modules (rtde_control, rtde_receive, rtde_io) sharing one fake arm.

    ``moveL(pose, speed, acceleration, asynchronous)`` starts a motion that advances at
    ``speed`` per ``getAsyncOperationProgress`` poll-second; ``estop_after`` polls of a motion
    press the e-stop; ``stall`` keeps a motion from finishing (a timeout)."""

    def __init__(self):
        self.calls: list[tuple] = []
        self.tcp = np.array([0.3, 0.0, 0.3, np.pi, 0.0, 0.0])
        self.flange_offset = np.eye(4)
        self.target = None
        self.progress_polls = 0
        self.estop_after: int | None = None
        self.estop = False
        self.protective = False
        self.stall = False
        fake = self

        class RTDEControlInterface:
            def __init__(self, hostname, frequency=-1.0, flags=1, ur_cap_port=50002,
                         rt_priority=0):  # fmt: skip
                fake.calls.append(("RTDEControlInterface", hostname))
                if hostname == "unreachable":
                    raise RuntimeError("One of the RTDE input registers are already in use!")

            def __getattr__(self, name):
                return fake._ctrl(name)

        class RTDEReceiveInterface:
            def __init__(self, hostname, frequency=-1.0, variables=(), verbose=False,
                         use_upper_range_registers=False, rt_priority=0):  # fmt: skip
                fake.calls.append(("RTDEReceiveInterface", hostname))
                if hostname == "unreachable":
                    raise RuntimeError("Timeout connecting to UR dashboard server.")

            def __getattr__(self, name):
                return fake._recv(name)

        class RTDEIOInterface:
            def __init__(self, hostname, verbose=False, use_upper_range_registers=False):
                fake.calls.append(("RTDEIOInterface", hostname))

            def setSpeedSlider(self, speed):  # noqa: N802
                fake.calls.append(("setSpeedSlider", speed))
                return True

            def disconnect(self):
                fake.calls.append(("io.disconnect",))

        self.modules = {
            "rtde_control": SimpleNamespace(RTDEControlInterface=RTDEControlInterface),
            "rtde_receive": SimpleNamespace(RTDEReceiveInterface=RTDEReceiveInterface),
            "rtde_io": SimpleNamespace(RTDEIOInterface=RTDEIOInterface),
        }

    CONTROL = ("moveL", "servoL", "servoStop", "stopL", "setTcp", "setPayload", "setWatchdog",
               "kickWatchdog", "getAsyncOperationProgress", "getActualToolFlangePose",
               "initPeriod", "waitPeriod", "stopScript", "disconnect")  # fmt: skip
    RECEIVE = ("getActualTCPPose", "isProtectiveStopped", "isEmergencyStopped", "getSafetyMode",
               "getRobotMode", "getSpeedScaling", "disconnect")  # fmt: skip

    def _ctrl(self, name):
        if name not in self.CONTROL:
            raise AttributeError(name)

        def call(*args):
            if name != "kickWatchdog":
                self.calls.append((name, *args))
            if name == "moveL":
                pose, speed, acc, asynchronous = args
                self.target, self.progress_polls = np.asarray(pose, float), 0
                return True
            if name == "getAsyncOperationProgress":
                if self.target is None:
                    return -1
                self.progress_polls += 1
                if self.estop_after is not None and self.progress_polls >= self.estop_after:
                    self.estop = True
                if self.stall:
                    return 0
                self.tcp, self.target = self.target, None
                return -1
            if name in ("stopL", "servoStop"):
                self.target = None
                return True
            if name == "getActualToolFlangePose":
                return list(self.tcp)
            if name == "initPeriod":
                return 0.0
            return True

        return call

    def _recv(self, name):
        if name not in self.RECEIVE:
            raise AttributeError(name)

        def call(*args):
            if name == "getActualTCPPose":
                return list(self.tcp)
            if name == "isEmergencyStopped":
                return self.estop
            if name == "isProtectiveStopped":
                return self.protective
            if name == "getSafetyMode":
                return 7 if self.estop else 1
            if name == "getRobotMode":
                return 7
            if name == "getSpeedScaling":
                return 1.0
            return True

        return call

    def motions(self):
        return [c for c in self.calls if c[0] in ("moveL", "servoL")]


# ------------------------------------------------------------------------------- flexivrdk 2.x


class FakeFlexiv:
    """flexivrdk 2.x: ``Robot(sn)`` with joint groups, ``Mode``, ``NrtCartesianCmd``, ``Tool``,
    ``ToolParams``; ``SendCartesianMotionForce`` moves the TCP to the command's pose."""

    def __init__(self):
        self.calls: list[tuple] = []
        self.tcp = [0.5, 0.0, 0.4, 0.0, 1.0, 0.0, 0.0]
        self.fault = False
        self.estop_released = True
        self.stall = False
        fake = self

        class Mode:
            IDLE = "IDLE"
            NRT_CARTESIAN_MOTION_FORCE = "NRT_CARTESIAN_MOTION_FORCE"

        class JointGroup:
            ARMS = "ARMS"

        class NrtCartesianCmd:
            def __init__(self, pose_d, wrench_d=(), twist_d=(), max_linear_vel=0.5,
                         max_angular_vel=1.0, max_linear_acc=2.0, max_angular_acc=5.0):  # fmt: skip
                self.pose_d, self.max_linear_vel = list(pose_d), max_linear_vel
                self.max_linear_acc = max_linear_acc

        class ToolParams:
            mass = 0.0
            CoM = (0.0, 0.0, 0.0)
            tcp_location = (0.0,) * 7

        class Tool:
            def __init__(self, robot):
                self.names = ["Flange"]

            def exist(self, name):
                return name in self.names

            def Add(self, name, params):  # noqa: N802
                fake.calls.append(("Tool.Add", name, list(params.tcp_location), params.mass))
                self.names.append(name)

            def Switch(self, name):  # noqa: N802
                fake.calls.append(("Tool.Switch", name))

            def Remove(self, name):  # noqa: N802
                self.names.remove(name)

        class Robot:
            def __init__(self, robot_sn, network_interface_whitelist=(), verbose=True):
                fake.calls.append(("Robot", robot_sn))

            def fault(self):
                return fake.fault

            def ClearFault(self, timeout_sec=30):  # noqa: N802
                fake.fault = False
                return True

            def estop_released(self):
                return fake.estop_released

            def Enable(self):  # noqa: N802
                fake.calls.append(("Enable",))

            def operational(self):
                return True

            def busy(self):
                return False

            def groups(self):
                return [JointGroup.ARMS]

            def SwitchMode(self, mode):  # noqa: N802
                fake.calls.append(("SwitchMode", mode))

            def SetForceControlAxis(self, group, enabled_axes, max_linear_vel=()):  # noqa: N802
                fake.calls.append(("SetForceControlAxis", group, list(enabled_axes)))

            def states(self):
                s = SimpleNamespace(tcp_pose=list(fake.tcp), flange_pose=list(fake.tcp))
                return {JointGroup.ARMS: s}

            def SendCartesianMotionForce(self, cmds):  # noqa: N802
                ((group, cmd),) = cmds.items()
                fake.calls.append(("SendCartesianMotionForce", group, cmd.pose_d,
                                   cmd.max_linear_vel))  # fmt: skip
                if not fake.stall:
                    fake.tcp = list(cmd.pose_d)

            def Stop(self):  # noqa: N802
                fake.calls.append(("Stop",))

        self.module = SimpleNamespace(Robot=Robot, Mode=Mode, JointGroup=JointGroup,
                                      NrtCartesianCmd=NrtCartesianCmd, Tool=Tool,
                                      ToolParams=ToolParams)  # fmt: skip

    def motions(self):
        return [c for c in self.calls if c[0] == "SendCartesianMotionForce"]


__all__ = ["FakeFlexiv", "FakeInspireSerial", "FakeRTDE", "from_quat_pose", "from_rotvec_pose",
           "inspire_modbus_server", "to_quat_pose"]  # fmt: skip


# ------------------------------------------------------------------------------- pyrealsense2


class FakeRealSense:
    """pyrealsense2 with the real names, streaming one synthetic depth image (z16 at the
    device's depth units) and an RGB image; ``pointcloud.calculate`` deprojects like the SDK
    (pinhole, depth × depth_scale, (0, 0, 0) where there is no return)."""

    def __init__(self, depth_m: np.ndarray, fx=600.0, fy=600.0, ppx=None, ppy=None,
                 depth_scale=0.001):  # fmt: skip
        h, w = depth_m.shape
        self.z16 = np.rint(depth_m / depth_scale).astype(np.uint16)
        self.rgb = np.zeros((h, w, 3), np.uint8)
        self.rgb[..., 0] = 200
        self.rgb[: h // 2, :, 1] = 255
        intr = SimpleNamespace(fx=fx, fy=fy, ppx=w / 2 if ppx is None else ppx,
                               ppy=h / 2 if ppy is None else ppy, width=w, height=h,
                               coeffs=[0.0] * 5)  # fmt: skip
        ext = SimpleNamespace(rotation=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                              translation=[0.015, 0.0, 0.0])  # fmt: skip
        self.calls: list[tuple] = []
        fake = self

        class Profile:
            def as_video_stream_profile(self):
                return self

            def get_intrinsics(self):
                return intr

            def get_extrinsics_to(self, other):
                return ext

        class Frame:
            def __init__(self, data):
                self.data = data

            def get_profile(self):
                return Profile()

            def as_depth_frame(self):
                return self

            def get_data(self):
                return self.data

        class Frameset:
            def get_depth_frame(self):
                return Frame(fake.z16)

            def get_color_frame(self):
                return Frame(fake.rgb)

            def get_timestamp(self):
                return 1234.5

        class Points:
            def __init__(self, depth):
                z = depth.data.astype(np.float64) * depth_scale
                v, u = np.mgrid[0:h, 0:w]
                x = (u - intr.ppx) / intr.fx * z
                y = (v - intr.ppy) / intr.fy * z
                self.xyz = np.stack([x, y, z], -1).reshape(-1, 3).astype(np.float32)
                uv = np.stack([(u + 0.5) / w, (v + 0.5) / h], -1).reshape(-1, 2)
                self.uv = uv.astype(np.float32)

            def get_vertices(self):
                return self.xyz.view([("x", "f4"), ("y", "f4"), ("z", "f4")]).reshape(-1)

            def get_texture_coordinates(self):
                return self.uv.view([("u", "f4"), ("v", "f4")]).reshape(-1)

        class pointcloud:  # noqa: N801 - the SDK's names
            def map_to(self, frame):
                fake.calls.append(("map_to",))

            def calculate(self, depth):
                return Points(depth)

        class _Filter:
            def process(self, frame):
                fake.calls.append(("filter", type(self).__name__))
                return frame

        class spatial_filter(_Filter):  # noqa: N801
            pass

        class temporal_filter(_Filter):  # noqa: N801
            pass

        class hole_filling_filter(_Filter):  # noqa: N801
            pass

        class config:  # noqa: N801
            def enable_device(self, serial):
                fake.calls.append(("enable_device", serial))

            def enable_stream(self, stream, w_, h_, fmt, fps):
                fake.calls.append(("enable_stream", stream, w_, h_, fmt, fps))

        class Device:
            def first_depth_sensor(self):
                return SimpleNamespace(get_depth_scale=lambda: depth_scale)

            def get_info(self, key):
                return {"name": "Intel RealSense D415", "serial": "0001",
                        "firmware": "5.16"}[key]  # fmt: skip

        class pipeline:  # noqa: N801
            def start(self, cfg):
                fake.calls.append(("start",))
                return SimpleNamespace(get_device=lambda: Device())

            def wait_for_frames(self, timeout_ms=5000):
                return Frameset()

            def stop(self):
                fake.calls.append(("stop",))

        self.module = SimpleNamespace(
            pipeline=pipeline, config=config, pointcloud=pointcloud,
            spatial_filter=spatial_filter, temporal_filter=temporal_filter,
            hole_filling_filter=hole_filling_filter,
            stream=SimpleNamespace(depth="depth", color="color"),
            format=SimpleNamespace(z16="z16", rgb8="rgb8"),
            camera_info=SimpleNamespace(name="name", serial_number="serial",
                                        firmware_version="firmware"),
        )  # fmt: skip
