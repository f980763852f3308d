"""The pick cycle (docs/design.md §10): capture → plan → reachable grasp → pre-shape → pre-grasp →
approach → close → judge → lift → place → ``record_trial``.

One ``GraspExecutor`` drives any ``Cell`` — real devices or the simulated twins — through the
HTTP service with the SDK. Frames: the camera's points go to the service with the cell's
camera → base pose, so the plan's poses are converted to the base frame with that pose; every
target is a TCP (hand wrist frame) pose in the base frame, and the flange → hand transform
lives on the arm (its TCP), never here.

Safety, in order, before anything moves: the TCP of every target (pre-grasp, grasp, lift) in
the workspace box; the posed hand's collision spheres (pre-shape at the pre-grasp and the grasp,
the closed posture at the lift) in the box and ``clearance`` above the table; inverse
kinematics of the arm model within its joint limits (``kinematics``). Grasps failing any check
are skipped for the next-ranked one. Every step has a timeout (on the cell's clock); any
exception stops the arm and opens the hand before it propagates. ``dry_run`` prints each motion
and sends none; ``confirm`` (a callable) is asked once before the first motion.

Plate policies (``plate_policy``, docs/robots.md): what a cycle does when no grasp passes the
confidence cut. ``none`` stops there (``no_grasp``); ``below-cut`` asks every plan for
fallback grasps and executes the best one that passes the checks (marked ``below_cut`` in the
trial: the data the model lacks there); ``look-again`` (a wrist camera) first moves the camera
parallel to the table over the object the image border cuts (the plan's ``look_again``,
``planning.look_again.look_again_pose``), captures and plans again, and executes that plan's
best grasp above the cut or, with none, its best below; where the border cuts nothing it does
what ``below-cut`` does. These are the simulator's measured plate policies (``sim bench
--fallback``), step for step.

Judging from the hand's feedback: a finger that was told to close and stopped by the force
limit (STATUS 3), or rests with a force of at least a tenth of the limit (FORCE_ACT), is on
the object; the grasp holds when at least two closing actuators are (one when only one closes).
Closed on air, every finger reaches its target with no force.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .base import STATUS_FORCE_STOP, STATUS_STOPPED, actuator_vector
from .cell import Cell
from .errors import (
    MotionTimeoutError,
    RobotError,
    SafetyStopError,
    UnreachableError,
    WorkspaceError,
)

__all__ = ["PLATE_POLICIES", "GraspExecutor", "PickResult", "judge_grasp"]

#: What a cycle does when no grasp passes the confidence cut (module docstring).
PLATE_POLICIES = ("none", "below-cut", "look-again")

OPEN = [1000] * 6
_CLOSING_UNITS = 50  # an actuator whose grasp target is this far below its pre-shape closes
_PRESSING = 0.1  # ... and is on the object when its force reads this share of the limit


def judge_grasp(
    status: np.ndarray,
    actuators: np.ndarray,
    target: np.ndarray,
    preshape: np.ndarray,
    forces: np.ndarray,
    force_limit: float,
) -> bool:
    """True when the hand holds something (see the module docstring); all (6,) device units."""
    status, target = np.asarray(status), np.asarray(target)
    preshape, forces = np.asarray(preshape), np.asarray(forces)
    closing = (preshape - target) > _CLOSING_UNITS
    if not closing.any():
        closing = np.ones(6, bool)
    # A free finger at rest reads almost no force; one pressing on the object reads a good part
    # of the limit even when it got close to its (past-contact) target.
    pressing = forces >= _PRESSING * max(float(force_limit), 1.0)
    on_object = closing & ((status == STATUS_FORCE_STOP) | pressing)
    return int(on_object.sum()) >= min(2, int(closing.sum()))


@dataclass
class PickResult:
    """One attempt.

    Attributes:
        executed: a grasp was chosen and motion began (False: no grasp, none reachable,
            dry run).
        success: the label recorded (the simulator's truth when it has one, else ``judged``).
        judged: the hand-feedback verdict after the lift (None if it never got there).
        reason: ``ok``, ``empty`` (closed on air), ``dropped`` (lost in the lift or place),
            ``no_grasp``, ``unreachable``, ``outside_workspace``, ``timeout``, ``safety_stop``,
            ``robot_error``, ``dry_run``.
        grasp: the SDK ``Grasp`` executed (or planned, in a dry run); rank its rank in the plan.
        skipped: {reason: count} of better-ranked grasps that failed a check.
        trial_id: the stored trial's id ("" if none).
        truth: what the ``truth`` hook reported per step (simulator only).
        steps: [(step, seconds on the cell's clock)]; motions: [(step, (4, 4) target)].
        plan_ms: planning round trip (wall clock), both plans of a second look; error: the
            exception text.
        below_cut: the grasp came from the plan's fallback grasps (``plate_policy``).
        looked_again: the camera moved for a second look before the grasp was chosen.
    """

    executed: bool
    success: bool
    reason: str
    judged: bool | None = None
    grasp: Any = None
    rank: int = -1
    skipped: dict = field(default_factory=dict)
    trial_id: str = ""
    truth: dict = field(default_factory=dict)
    steps: list = field(default_factory=list)
    motions: list = field(default_factory=list)
    plan_ms: float = 0.0
    error: str = ""
    below_cut: bool = False
    looked_again: bool = False


class _Aborted(RobotError):
    """The operator declined the first motion."""


class GraspExecutor:
    """Runs pick cycles on ``cell`` with grasps from ``client`` (a ``GraspClient``).

    Args:
        cell: the opened cell (``connect_cell``).
        client: the service's SDK client.
        source: ``real`` or ``sim`` (the trial store's source).
        dry_run: print every motion, send none, record nothing.
        confirm: asked with a description before the first motion; False aborts. None: no
            question (the cell file's ``safety.confirm`` and ``--yes`` decide who passes one).
        truth: simulator hook ``truth(step) -> value`` at ``lifted`` and ``placed``; its
            ``placed`` value (bool) becomes the label.
        top_k, plan_options: what ``client.plan`` gets (num_seeds, seed, min_score, mode…).
        plate_policy: ``PLATE_POLICIES`` (module docstring); ``look-again`` needs
            ``camera.mount: wrist``.
        log: where progress lines go.
    """

    def __init__(
        self,
        cell: Cell,
        client: Any,
        *,
        source: str = "real",
        dry_run: bool = False,
        confirm: Callable[[str], bool] | None = None,
        truth: Callable[[str], Any] | None = None,
        top_k: int = 5,
        plan_options: dict | None = None,
        plate_policy: str = "none",
        run_id: str | None = None,
        log: Callable[[str], None] | None = None,
    ):
        from multigrasp.hands.hand import get_hand

        from .kinematics import ArmKinematics

        self.cell, self.client, self.config = cell, client, cell.config
        self.source, self.dry_run = source, dry_run
        self.confirm, self.truth = confirm, truth
        self.top_k, self.plan_options = int(top_k), dict(plan_options or {})
        if plate_policy not in PLATE_POLICIES:
            raise ValueError(f"plate_policy must be one of {PLATE_POLICIES}")
        if plate_policy == "look-again" and self.config.camera.mount != "wrist":
            raise ValueError("plate policy look-again moves the camera: it needs a wrist camera "
                             "(camera.mount: wrist)")  # fmt: skip
        if plate_policy != "none":  # the grasps below the cut come with every plan
            self.plan_options.setdefault("fallback", self.top_k)
        self.plate_policy = plate_policy
        self.run_id = run_id or uuid.uuid4().hex[:8]
        self.log = log or (lambda s: None)
        self.hand_model = get_hand(self.config.hand.profile)
        self.kinematics = ArmKinematics(
            self.config.arm.kinematics, tcp=self.config.flange_to_hand()
        )
        self.workspace = self.config.workspace()
        self._q_home: np.ndarray | None = None
        self._confirmed = confirm is None
        self.attempts = 0

    # ------------------------------------------------------------------ helpers
    def _step(self, res: PickResult, name: str) -> None:
        res.steps.append((name, float(self.cell.clock())))

    def _move(self, res: PickResult, name: str, T: np.ndarray, speed: float) -> None:
        a = self.config.arm
        res.motions.append((name, np.asarray(T).copy()))
        if self.dry_run:
            self.log(f"[dry-run] {name}: move_linear to {np.round(T[:3, 3], 4).tolist()} m at "
                     f"{speed} m/s")  # fmt: skip
            return
        self._step(res, name)
        self.cell.arm.move_linear(T, speed, a.acceleration, timeout=self.config.safety.step_timeout)

    def _hand(self, res: PickResult, name: str, fn: str, values) -> None:
        if self.dry_run:
            self.log(f"[dry-run] hand {fn}({list(map(int, values))})")
            return
        getattr(self.cell.hand, fn)(list(map(int, values)))

    def _wait_hand(self, timeout: float) -> None:
        t0 = self.cell.clock()
        while True:
            self.cell.sleep(0.02)
            if np.all(np.isin(self.cell.hand.status(), list(STATUS_STOPPED))):
                return
            if self.cell.clock() - t0 > timeout:
                return  # a finger still creeping after the timeout is judged as it stands

    def _joints(self, posture: Any) -> np.ndarray:
        h = self.hand_model
        return np.array([posture.joints[n] for n in h.joint_names], np.float64)

    def _check_hand(self, T: np.ndarray, q: np.ndarray, what: str) -> None:
        c, r = self.hand_model.sphere_cover(q[None])
        pts = np.asarray(c[0], np.float64) @ T[:3, :3].T + T[:3, 3]
        self.workspace.check_points(pts, np.asarray(r, np.float64), what)

    def _targets(self, grasp: Any, cam: np.ndarray) -> dict[str, np.ndarray]:
        H = cam @ grasp.hand_pose.matrix()
        P = cam @ grasp.pregrasp_hand_pose.matrix()
        L = H.copy()
        L[2, 3] += self.config.safety.lift_height
        return {"pregrasp": P, "grasp": H, "lift": L}

    def check_grasp(self, grasp: Any, cam: np.ndarray) -> dict[str, np.ndarray]:
        """Targets of ``grasp`` (base frame) after every safety and reach check; raises
        WorkspaceError or UnreachableError naming the first one that fails."""
        t = self._targets(grasp, cam)
        pre = self._joints(grasp.posture.preshape)
        closed = self._joints(grasp.posture.grasp)
        for name, T in t.items():
            self.workspace.check(T, name)
        self._check_hand(t["pregrasp"], pre, "pre-grasp")
        self._check_hand(t["grasp"], pre, "grasp")
        self._check_hand(t["lift"], closed, "lift")
        q = self._q_home
        for name in ("pregrasp", "grasp", "lift"):
            q = self.kinematics.inverse(t[name], q)
        return t

    def home_joints(self) -> np.ndarray:
        """IK of the home pose; on first use also checks home and drop against the workspace
        and the arm's reach (a cell-file error, raised before anything moves)."""
        if self._q_home is None:
            home, drop = self.config.arm.home.matrix4(), self.config.arm.drop.matrix4()
            self.workspace.check(home, "arm.home")
            self.workspace.check(drop, "arm.drop")
            q = self.kinematics.inverse(home)
            self.kinematics.inverse(drop, q)
            self._q_home = q
        return self._q_home

    def _confirm_once(self, text: str) -> None:
        if self._confirmed or self.dry_run:
            return
        if not self.confirm(text):
            raise _Aborted("the operator declined the first motion; nothing moved")
        self._confirmed = True

    def go_home(self) -> None:
        """Move to ``arm.home`` (out of the camera's view), confirmed like any first motion."""
        home = self.config.arm.home.matrix4()
        self.home_joints()
        self._confirm_once(f"first motion: home at {np.round(home[:3, 3], 3).tolist()} m (base)")
        res = PickResult(False, False, "home")
        try:
            self._move(res, "home", home, self.config.arm.speed)
        except BaseException as exc:
            self._recover(res, exc, "robot_error")
            raise

    # ------------------------------------------------------------------ the cycle
    def pick(self, label: str | None = None) -> PickResult:
        """One attempt; returns its ``PickResult`` (after recording the trial). Safety stops
        and operator aborts propagate after the arm stopped and the hand opened."""
        self.attempts += 1
        self.home_joints()
        res = PickResult(False, False, "no_grasp")
        self.last = res  # what a caller catching a safety stop inspects
        gs, cam = self._plan(res)
        below = len(gs) == 0 and self.plate_policy != "none"
        if below and self.plate_policy == "look-again" and gs.look_again is not None:
            moved, second = self._guarded(res, label, lambda: self._look_again(res, gs, cam))
            if not moved:
                return res  # the move failed: the arm stopped, the hand opened
            if second is not None:
                (gs, cam), res.looked_again = second, True
        if below and len(gs) == 0 and gs.fallback is not None:
            gs, res.below_cut = gs.fallback, True
        if len(gs) == 0:
            self._home_after_look(res)
            return res
        skipped: dict[str, int] = {}
        chosen = None
        for rank, g in enumerate(gs):
            try:
                targets = self.check_grasp(g, cam)
            except WorkspaceError:
                skipped["outside_workspace"] = skipped.get("outside_workspace", 0) + 1
                continue
            except UnreachableError:
                skipped["unreachable"] = skipped.get("unreachable", 0) + 1
                continue
            chosen = (rank, g, targets)
            break
        res.skipped = skipped
        if chosen is None:
            res.reason = "unreachable" if skipped.get("unreachable") else "outside_workspace"
            self.log(f"no grasp passes the checks ({skipped})")
            self._home_after_look(res)
            return res
        rank, g, targets = chosen
        res.executed, res.reason = not self.dry_run, "dry_run" if self.dry_run else "ok"
        res.grasp, res.rank = g, rank
        self._confirm_once(
            f"first motion: pre-grasp at {np.round(targets['pregrasp'][:3, 3], 3).tolist()} m "
            f"(base), {g.grasp_type} grasp"
        )
        if self._guarded(res, label, lambda: self._execute(res, g, targets))[0]:
            self._record(res, label)
        return res

    def _plan(self, res: PickResult) -> tuple[Any, np.ndarray]:
        """Capture and plan from where the camera is: (GraspSet, (4,4) camera → base)."""
        cfg, cell = self.config, self.cell
        t_plan = time.perf_counter()
        frame = cell.camera.capture()
        cam = cfg.camera_pose_now(cell.arm)
        gs = self.client.plan(frame.points, hand=cfg.hand.profile, top_k=self.top_k,
                              camera_pose=cam, **self.plan_options)  # fmt: skip
        res.plan_ms += (time.perf_counter() - t_plan) * 1000.0
        return gs, cam

    def _guarded(
        self, res: PickResult, label: str | None, motion: Callable[[], Any]
    ) -> tuple[bool, Any]:
        """(True, ``motion()``'s value); on a failure the arm stops and the hand opens
        (``_recover``): a timeout or robot error gives (False, None) after recording the
        attempt, a safety stop, an operator abort or anything else propagates after recording."""
        try:
            return True, motion()
        except (SafetyStopError, _Aborted) as exc:
            self._recover(res, exc, "safety_stop")
            self._record(res, label)
            raise
        except MotionTimeoutError as exc:
            self._recover(res, exc, "timeout")
        except RobotError as exc:
            self._recover(res, exc, "robot_error")
        except BaseException as exc:  # KeyboardInterrupt, a bug: stop first, then propagate
            self._recover(res, exc, "robot_error")
            self._record(res, label)
            raise
        self._record(res, label)
        return False, None

    def look_again_target(self, gs: Any, cam: np.ndarray) -> np.ndarray:
        """(4,4) TCP target (base) of a second look at ``gs.look_again``: the TCP moved as
        far as the camera must (parallel to the table, ``look_again_pose``), after the
        workspace, hand-clearance and reach checks (WorkspaceError, UnreachableError). The
        move is a translation at the observation height; the scene below is not checked."""
        from multigrasp.planning.look_again import look_again_pose

        point = np.asarray(gs.look_again, np.float64)
        if gs.frame == "camera":
            point = cam[:3, :3] @ point + cam[:3, 3]
        moved = look_again_pose(cam, point)
        if moved is None:
            raise UnreachableError("the camera looks parallel to the table: no second look")
        T = np.asarray(self.cell.arm.pose(), np.float64).copy()
        T[:3, 3] += moved[:3, 3] - cam[:3, 3]
        self.workspace.check(T, "look_again")
        # the hand hangs below the camera, open as a cycle leaves it: in the box, off the table
        self._check_hand(T, np.asarray(self.hand_model.chain.open, np.float64), "look_again")
        self.kinematics.inverse(T, self._q_home)
        return T

    def _look_again(self, res: PickResult, gs: Any, cam: np.ndarray) -> Any:
        """Move for a second look and plan there: (GraspSet, camera pose), or None when the
        look's target fails a check (nothing moved; the first plan's grasps stay)."""
        try:
            T = self.look_again_target(gs, cam)
        except (WorkspaceError, UnreachableError) as exc:
            self.log(f"no second look: {exc}")
            return None
        self._confirm_once(f"first motion: a second look from {np.round(T[:3, 3], 3).tolist()} "
                           "m (base)")  # fmt: skip
        self._move(res, "look_again", T, self.config.arm.speed)
        return self._plan(res)

    def _home_after_look(self, res: PickResult) -> None:
        """Back to the observation pose after a second look that led to no grasp."""
        if res.looked_again:
            a = self.config.arm
            self._guarded(res, None, lambda: self._move(res, "home", a.home.matrix4(), a.speed))

    def _execute(self, res: PickResult, g: Any, t: dict[str, np.ndarray]) -> None:
        cfg = self.config
        a, s, h = cfg.arm, cfg.safety, cfg.hand
        pre = actuator_vector(g.posture.preshape)
        closed = actuator_vector(g.posture.grasp)
        self._hand(res, "preshape", "set_forces", [1000] * 6)
        self._hand(res, "preshape", "set_speeds", [1000] * 6)
        self._hand(res, "preshape", "set_actuators", pre)
        if not self.dry_run:
            self._step(res, "preshape")
            self._wait_hand(s.close_timeout)
        self._move(res, "pregrasp", t["pregrasp"], a.speed)
        self._move(res, "approach", t["grasp"], a.approach_speed)
        # Close: every actuator arrives together, the slowest at close_speed, so no finger
        # pushes a light object away before the thumb meets it.
        self._hand(res, "close", "set_forces", [h.force_limit] * 6)
        self._hand(res, "close", "set_speeds", self._close_speeds(pre, closed))
        self._hand(res, "close", "set_actuators", closed)
        if self.dry_run:
            self._move(res, "lift", t["lift"], a.lift_speed)
            self._move(res, "place", a.drop.matrix4(), a.speed)
            self._hand(res, "release", "set_actuators", OPEN)
            self._move(res, "home", a.home.matrix4(), a.speed)
            return
        self._step(res, "close")
        self._wait_hand(s.close_timeout)
        if not self._holding(pre, closed):
            res.reason, res.judged = "empty", False
            self._release_and_retreat(res, t)
            return
        self._move(res, "lift", t["lift"], a.lift_speed)
        res.judged = self._holding(pre, closed)
        if self.truth is not None:
            res.truth["lifted"] = self.truth("lifted")
        self._move(res, "place", a.drop.matrix4(), a.speed)
        held_at_drop = self._holding(pre, closed)
        self._hand(res, "release", "set_speeds", [1000] * 6)
        self._hand(res, "release", "set_actuators", OPEN)
        self._step(res, "release")
        self._wait_hand(s.close_timeout)
        self.cell.sleep(0.3)  # the object falls clear before the next view
        if self.truth is not None:
            res.truth["placed"] = self.truth("placed")
        res.judged = bool(res.judged and held_at_drop)
        res.success = bool(res.truth["placed"]) if "placed" in res.truth else res.judged
        res.reason = "ok" if res.success else "dropped"
        self._move(res, "home", a.home.matrix4(), a.speed)

    def _close_speeds(self, pre: np.ndarray, closed: np.ndarray) -> list[int]:
        h = self.hand_model
        q0 = h.actuators_to_joints(pre[None].astype(float))[0][h.chain.act_joint]
        q1 = h.actuators_to_joints(closed[None].astype(float))[0][h.chain.act_joint]
        vmax = np.array([act.max_speed for act in h.profile.actuators])
        t = np.abs(q1 - q0) / vmax  # s each actuator needs at full speed
        T = max(float(t.max()), 1e-6) * 1000.0 / self.config.hand.close_speed
        return [int(np.clip(np.ceil(1000.0 * ti / T), 1, 1000)) for ti in t]

    def _holding(self, pre: np.ndarray, closed: np.ndarray) -> bool:
        hand = self.cell.hand
        return judge_grasp(hand.status(), hand.actuators(), closed, pre, hand.forces(),
                           self.config.hand.force_limit)  # fmt: skip

    def _release_and_retreat(self, res: PickResult, t: dict[str, np.ndarray]) -> None:
        a = self.config.arm
        self.cell.hand.set_speeds([1000] * 6)  # the close speeds were slow for some actuators
        self.cell.hand.set_actuators(OPEN)
        self._wait_hand(self.config.safety.close_timeout)
        self._move(res, "retreat", t["pregrasp"], a.approach_speed)
        self._move(res, "home", a.home.matrix4(), a.speed)

    def _recover(self, res: PickResult, exc: BaseException, reason: str) -> None:
        """Stop the arm and open the hand, whatever failed (each guarded on its own)."""
        res.reason, res.success, res.error = reason, False, str(exc)
        self.log(f"{reason}: {exc}; stopping the arm and opening the hand")
        try:
            self.cell.arm.stop()
        except Exception as e2:  # report, keep going: opening the hand still matters
            self.log(f"arm stop failed: {e2}")
        try:
            self.cell.hand.set_actuators(OPEN)
        except Exception as e2:
            self.log(f"hand open failed: {e2}")

    def _record(self, res: PickResult, label: str | None) -> None:
        if self.dry_run or not res.executed or res.grasp is None:
            return
        tid = f"{self.config.name}-{self.run_id}-{label or self.attempts}"
        meta = {
            "cell": self.config.name,
            "reason": res.reason,
            "judged": res.judged,
            "rank": res.rank,
            "grasp_type": res.grasp.grasp_type,
            "error": res.error[:300],
            "below_cut": res.below_cut,
            "looked_again": res.looked_again,
        }
        if res.truth:
            meta["truth"] = {k: (v if isinstance(v, bool | int | float | str) else str(v))
                             for k, v in res.truth.items()}  # fmt: skip
        receipt = self.client.record_trial(res.grasp, res.success, source=self.source,
                                           metadata=meta, trial_id=tid)  # fmt: skip
        res.trial_id = receipt.trial_id
