"""Clearing a plate (docs/design.md §11): render → plan → execute the best grasp → repeat.

One plate is a scene made from ``(seed, plate index)``; its clearing loop runs attempts until
the table is empty or ``max_failures`` attempts in a row failed. After a success the lifted
object is removed and the world settles; after a failure the world settles too, so whatever
the hand knocked over stays knocked over (as on a real table). Every attempt re-renders the
live objects at their settled poses.

Everything is derived from ``(seed, plate index, attempt index)`` — the scene, the depth noise
of each render, the planner's seed, the shake direction of each trial — so a plate clears the
same way in any process, any order, any number of times. That is what makes ``sim collect``
resumable and ``sim bench`` reproducible.

Policies (the hand and the planner mode):

* ``explore``: the paper's data-collection policy on the Inspire hand (a random grasp type per
  seed, its highest antipodal score, collision-free);
* ``model``: exploit on the Inspire hand with the shipped decision model, or the antipodal
  prior when none is shipped (the planner's ``models["ranking"]`` says which);
* ``two-finger``: the ``parallel_jaw`` hand executing the representation's best antipodal
  grasp (exploit; the parallel jaw has one type and no decision model).

Units: metres, seconds; ``plan_ms``/``render_ms`` in milliseconds (wall clock).
"""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from multigrasp.errors import InvalidParameterError
from multigrasp.hands.hand import Hand, get_hand
from multigrasp.models.features import seed_neighbourhoods
from multigrasp.planning.look_again import look_again_pose
from multigrasp.planning.options import PlanOptions
from multigrasp.planning.response import empty_stage

from .camera import SIM_STREAM, DepthCamera
from .objects import ALL_CATEGORIES, CATEGORIES, SimObject, load_objects
from .physics import SimWorld
from .scenes import REGION, TABLE_SIZE, Scene, _camera_pose, _place, make_scene, make_table
from .trial import TrialGrasp, run_trial

__all__ = [
    "Attempt",
    "ObjectSource",
    "POLICIES",
    "Plate",
    "PlateRunner",
    "Policy",
    "clear_plate",
    "make_plate",
    "plate_seed",
]

MAX_OBJECTS = 12  # objects per plate are drawn uniformly from 1..MAX_OBJECTS
MAX_FAILURES = 3  # failed attempts in a row that end a plate
FELL_OFF_Z = -0.02  # m: an object whose lowest point is this far below the table top fell off
#: grasp points per plan: an attempt executes one grasp, and half the service's 1024 seeds
#: still cover every object of a plate while halving the representation's cost
PLAN_SEEDS = 512


#: Plate-level policies for an attempt whose plan has no grasp above the cut (``Policy``).
FALLBACKS = ("none", "below-cut", "wider", "look-again")
#: The ``"wider"`` policy's second look: four times the seeds, four times the candidates kept
#: for the collision check and up to four cells per seed. A plan's budget is sized for speed,
#: and where every candidate collided (most attempts without a grasp: docs/experiments.md,
#: "Clearing the plate"), collision-free grasps are often among the cells it left unchecked.
WIDER_SEARCH = {"num_seeds": 4 * PLAN_SEEDS, "max_candidates": 2000, "candidates_per_seed": 4}
#: Plan options every attempt sets from the policy, the plate and the camera itself.
SIM_SET = frozenset({"camera_pose", "mode", "hand", "seed", "top_k", "num_seeds",
                     "explore_types", "min_score"})  # fmt: skip


@dataclass(frozen=True)
class Policy:
    """Which hand executes and how the planner ranks (``mode`` = exploit | explore).

    ``weights``: a checkpoint root (``<weights>/<hand>/model.safetensors``) for the planner's
    decision model instead of the shipped ``models/weights`` (e.g. a model trained on fewer
    trials); None keeps the shipped one.

    ``sample_top``: execute one of the planner's ``sample_top`` best collision-free grasps, drawn
    uniformly (seeded per attempt), instead of the best. With the decision model ranking, that
    is on-policy data collection: the trials land where the model is confident, which is where
    its confident mistakes are (the exploration policy's random types rarely go there).

    ``min_score``: the planner's exploit-mode ``min_score`` (None: the planner's default).

    ``explore_types``: explore mode's type choice, ``"uniform"`` (the paper's) or
    ``"uncertain"`` (drawn by the decision model's p·(1-p): active data collection).

    ``fallback``: what an attempt does when no grasp passes the exploit-mode confidence cut:
    ``"none"`` executes nothing (the attempt counts as a failure towards the plate's stop
    rule), ``"below-cut"`` executes the best collision-free grasp below the cut (re-planned
    with ``min_score`` 0; the trial is recorded like any other and marked ``fallback``),
    ``"wider"`` plans again with a wider search (``WIDER_SEARCH``) and executes its best grasp
    above the cut or, with none, its best one below (marked ``fallback``); either way the
    attempt is marked ``wider``. ``"look-again"``: where the image border cuts an object
    (the plan's ``look_again``, ``second_look``), a second look with the camera moved over
    it (a wrist camera's move), then as ``"wider"`` on that cloud (marked ``wider``); where
    it cuts none, as ``"below-cut"``. The robot cell's executor runs ``below-cut`` and
    ``look-again`` the same way (``cell run --plate-policy``).

    ``plan_options``: further plan options ((name, value) pairs of
    ``planning.options.PlanOptions``, e.g. a ranking term's scale) for every plan of the
    policy; not those the simulator sets itself (``SIM_SET``)."""

    name: str
    hand: str
    mode: str
    weights: str | None = None
    sample_top: int = 1
    min_score: float | None = None
    explore_types: str = "uniform"
    fallback: str = "none"
    plan_options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if self.fallback not in FALLBACKS:
            raise ValueError(f"fallback must be one of {FALLBACKS}")
        given = dict(self.plan_options)
        if set(given) & SIM_SET:
            raise ValueError(f"the simulator sets {sorted(set(given) & SIM_SET)} itself")
        try:
            PlanOptions.parse(**given)
        except InvalidParameterError as exc:  # it names the option
            raise ValueError(str(exc)) from None
        if self.sample_top < 1:
            raise ValueError("sample_top must be >= 1")
        if self.min_score is not None and not 0.0 <= self.min_score <= 1.0:
            raise ValueError("min_score must be in [0, 1]")


POLICIES: dict[str, Policy] = {
    "explore": Policy("explore", "inspire", "explore"),
    "model": Policy("model", "inspire", "exploit"),
    "two-finger": Policy("two-finger", "parallel_jaw", "exploit"),
    # on-policy collection (``sim collect --policy model``): the model's top 5, one at random
    "model-sample": Policy("model-sample", "inspire", "exploit", sample_top=5),
    # active collection (``sim collect --policy uncertain``): explore, the type by uncertainty
    "explore-uncertain": Policy(
        "explore-uncertain", "inspire", "explore", explore_types="uncertain"
    ),
}


@dataclass(frozen=True)
class ObjectSource:
    """Where plates get their objects: the builtin procedural categories, or a folder.

    Attributes:
        spec: ``"builtin"`` or a folder of OBJ/STL/PLY/URDF files.
        categories: builtin categories to draw from (None: the six of ``CATEGORIES``; any of
            ``ALL_CATEGORIES``); builtin only.
        tag: short, stable name of the set (part of every trial id): ``"builtin"`` (or
            ``"builtin-<categories>"``) or ``"dir-<hash of the files' relative paths and
            sizes>"``.
    """

    spec: str = "builtin"
    categories: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.categories is not None:
            unknown = sorted(set(self.categories) - set(ALL_CATEGORIES))
            if not self.builtin:
                raise ValueError("categories select builtin objects only")
            if unknown or not self.categories:
                raise ValueError(
                    f"unknown categories {unknown}; choose from {list(ALL_CATEGORIES)}"
                )

    @property
    def builtin(self) -> bool:
        return self.spec == "builtin"

    @property
    def tag(self) -> str:
        if self.builtin:
            return "builtin" + ("-" + "-".join(self.categories) if self.categories else "")
        root = Path(self.spec)
        h = hashlib.sha1()
        for p in sorted(q for q in root.rglob("*") if q.is_file()):
            h.update(f"{p.relative_to(root).as_posix()}:{p.stat().st_size};".encode())
        return "dir-" + h.hexdigest()[:10]

    def load(self, skipped: list | None = None) -> list[SimObject] | None:
        """The folder's objects (None for builtin); load once per process, it takes seconds.
        ``skipped`` collects (path, reason) of files that cannot be objects."""
        if self.builtin:
            return None
        if not Path(self.spec).is_dir():
            raise ValueError(f"--objects {self.spec} is not a directory")
        objects = load_objects(self.spec, skipped=skipped)
        if not objects:
            raise ValueError(f"no usable OBJ/STL/PLY/URDF objects under {self.spec}")
        return objects


@dataclass
class Attempt:
    """One attempt on a plate: a plan and, when it returned a grasp, its executed trial.

    Attributes:
        plate: plate index; attempt: attempt index on the plate (0, 1, ...); trial: index of
            the executed trial on the plate (-1 when the planner returned no grasp).
        executed: a grasp was executed (False: ``reason == "no_grasp"``).
        fallback: the executed grasp came from below the confidence cut (``Policy.fallback``).
        wider: the grasp (or its absence) came from the ``"wider"`` policy's second plan.
        success, reason: the trial's verdict (``TrialResult.reason`` or ``"no_grasp"``).
        why: for an attempt without a grasp, the planner stage whose survivors ran out
            (``no_grasp_stage``: ``surface``, ``width``, ``cone``, ``floor``, ``cut``,
            ``pose``, ``collision``); for a fallback trial, why the cut was needed (the first
            plan's); "" otherwise.
        target: scene index of the object the grasp aimed at (the label of the cloud point
            nearest the grasp centre), -1 if none; held: index of the object lifted, -1.
        target_name, target_category: that object's name and category ("" if none).
        features: (A,D,2) float32 representation of the executed grasp's seed (None if none).
        neighbourhood: (K,3) float32 the seed's raw local points in its angle-0 grasp frame,
            / max_width (``models.features.seed_neighbourhoods``; the ablation's input).
        a, d, c: the executed grasp's angle, depth and grasp-type indices.
        score: its ranking score.
        sim_time: simulated seconds of the trial (0 without one).
        trial_wall_s, plan_ms, render_ms: wall-clock costs (not reproducible; never stored).
        num_points: points in the rendered cloud.
    """

    plate: int
    attempt: int
    trial: int
    executed: bool
    success: bool
    reason: str
    fallback: bool = False
    wider: bool = False
    why: str = ""
    target: int = -1
    held: int = -1
    target_name: str = ""
    target_category: str = ""
    features: np.ndarray | None = None
    neighbourhood: np.ndarray | None = None
    a: int = -1
    d: int = -1
    c: int = -1
    score: float = 0.0
    sim_time: float = 0.0
    trial_wall_s: float = 0.0
    plan_ms: float = 0.0
    render_ms: float = 0.0
    num_points: int = 0


@dataclass
class Plate:
    """A cleared (or abandoned) plate: its attempts and how it ended.

    Attributes:
        index, scene_seed: plate index and the seed its scene was made from.
        num_objects: objects on the plate at the start; names/categories per object.
        attempts: in order.
        picked: objects lifted off; fell_off: objects knocked off the table.
        ranking: the planner's ``models["ranking"]`` (explore, decision-model, antipodal-prior).
        wall_s: wall-clock seconds for the whole plate (build, settle, render, plan, trials).
    """

    index: int
    scene_seed: int
    num_objects: int
    names: list[str]
    categories: list[str]
    attempts: list[Attempt] = field(default_factory=list)
    picked: int = 0
    fell_off: int = 0
    ranking: str = ""
    wall_s: float = 0.0


def plate_seed(seed: int, index: int) -> int:
    """The scene seed of plate ``index`` of a run seeded ``seed``: a stable 63-bit hash."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(2, np.uint64)[0] >> 1)


def _sub_seed(scene_seed: int, attempt: int, stream: int) -> int:
    """Independent stream ``stream`` (1 render noise, 2 planner, 3 trial, 4 the ``sample_top``
    draw) of one attempt."""
    ss = np.random.SeedSequence([scene_seed, attempt, stream])
    return int(ss.generate_state(1, np.uint32)[0])


def make_plate(
    seed: int,
    index: int,
    objects: Sequence[SimObject] | None = None,
    categories: Sequence[str] | None = None,
) -> tuple[int, Scene]:
    """(scene seed, scene) of plate ``index``: 1..MAX_OBJECTS objects resting on the table.

    ``objects`` None draws from the builtin ``categories`` (default all, ``make_scene``);
    otherwise objects are drawn with replacement from the given list and placed like
    ``make_scene`` places them.
    """
    s = plate_seed(seed, index)
    n = int(np.random.default_rng([s, 0]).integers(1, MAX_OBJECTS + 1))
    if objects is None:
        return s, make_scene(seed=s, num_objects=n, categories=categories or CATEGORIES)
    return s, _scene_of(s, n, objects)


def _scene_of(seed: int, n: int, pool: Sequence[SimObject]) -> Scene:
    """``make_scene`` for a fixed object list: same placement rules, same camera."""
    rng = np.random.default_rng(seed)
    area = np.asarray(REGION, dtype=float)
    limit = np.asarray(TABLE_SIZE) - 0.05
    chosen: list[SimObject] = []
    poses: list[np.ndarray] = []
    footprints: list[np.ndarray] = []
    while len(chosen) < n:
        obj = pool[int(rng.integers(len(pool)))]
        placed = _place(rng, obj, footprints, area, clutter=0.2, tries=50)
        if placed is None:
            if np.all(area >= limit):
                break  # the table is full: a plate with fewer objects
            area = np.minimum(area * 1.1, limit)
            continue
        chosen.append(obj)
        poses.append(placed[0])
        footprints.append(placed[1])
    camera_pose = _camera_pose(rng, (0.5, 0.7), np.deg2rad(15.0))
    return Scene(chosen, poses, make_table(), DepthCamera(pose=camera_pose, **SIM_STREAM), seed)


def _live_scene(world: SimWorld, live: np.ndarray) -> Scene:
    """The objects still on the table at their current poses (for rendering)."""
    s = world.scene
    poses = world.object_poses()
    idx = np.flatnonzero(live)
    return Scene([s.objects[i] for i in idx], [poses[i] for i in idx], s.table, s.camera, s.seed)


def _target(points: np.ndarray, labels: np.ndarray, centre: np.ndarray) -> int:
    """Label (index into the rendered objects) of the object point nearest ``centre`` (3,)."""
    obj = labels >= 0
    if not obj.any():
        return -1
    d = np.linalg.norm(points[obj] - centre, axis=1)
    return int(labels[obj][int(np.argmin(d))])


def clear_plate(
    seed: int,
    index: int,
    policy: Policy,
    planner,
    hand: Hand | None = None,
    objects: Sequence[SimObject] | None = None,
    max_failures: int = MAX_FAILURES,
    max_attempts: int | None = None,
    categories: Sequence[str] | None = None,
) -> Plate:
    """Clear plate ``index`` of the run seeded ``seed`` with ``policy``.

    Args:
        planner: a ``service.planner.Planner`` (in-process; one per worker).
        hand: the policy's ``Hand`` (default ``get_hand(policy.hand)``).
        objects: object pool of an ``--objects DIR`` run, None for builtin.
        max_failures: attempts in a row without a success that end the plate.
        max_attempts: hard cap on attempts (default 4 × objects + max_failures).
        categories: builtin categories of the plate's objects (default all).

    Returns:
        The ``Plate`` with every attempt, in order.
    """
    t_plate = time.perf_counter()
    hand = hand or get_hand(policy.hand)
    scene_seed, scene = make_plate(seed, index, objects, categories)
    n = len(scene.objects)
    plate = Plate(
        index, scene_seed, n, [o.name for o in scene.objects], [o.category for o in scene.objects]
    )
    world = SimWorld(scene, hand)
    world.settle()
    cap = max_attempts if max_attempts is not None else 4 * n + max_failures
    failures, trials = 0, 0
    for k in range(cap):
        live = ~world.removed
        if not live.any() or failures >= max_failures:
            break
        att = _attempt(world, live, policy, planner, hand, scene_seed, index, k, trials, plate)
        plate.attempts.append(att)
        if att.executed:
            trials += 1
        if att.success:
            world.remove(att.held)
            plate.picked += 1
            failures = 0
        else:
            failures += 1
        world.settle(max_time=1.0 if att.success else 2.0)
        plate.fell_off += _drop_fallen(world)
    plate.wall_s = time.perf_counter() - t_plate
    return plate


def _attempt(
    world: SimWorld,
    live: np.ndarray,
    policy: Policy,
    planner,
    hand: Hand,
    scene_seed: int,
    plate_index: int,
    k: int,
    trial_index: int,
    plate: Plate,
) -> Attempt:
    """Render the live objects, plan, execute the best grasp (if any)."""
    t0 = time.perf_counter()
    cloud = _live_scene(world, live).render(np.random.default_rng(_sub_seed(scene_seed, k, 1)))
    t1 = time.perf_counter()
    # top_k=1: the best grasp is the same, and collision checking stops at the first accepted
    plan = dict(
        camera_pose=cloud.camera_pose,
        mode=policy.mode,
        hand=hand,
        seed=_sub_seed(scene_seed, k, 2),
        top_k=policy.sample_top,
        num_seeds=PLAN_SEEDS,
        explore_types=policy.explore_types,
        **dict(policy.plan_options),
    )
    result = planner.plan(cloud.points, min_score=policy.min_score, **plan)
    g = result.grasps
    fallback, wider, why = False, False, no_grasp_stage(result.counts) if len(g) == 0 else ""
    if len(g) == 0 and policy.fallback != "none" and policy.mode == "exploit":
        look = policy.fallback == "look-again"
        pose = second_look(result, cloud.camera_pose) if look else None
        if policy.fallback == "wider" or pose is not None:
            # one more plan, searching wider or from the camera moved over the object the
            # border cuts: its grasps above the cut, else its best below it
            if pose is not None:
                scene = _live_scene(world, live)
                scene = replace(scene, camera=replace(scene.camera, pose=pose))
                cloud = scene.render(np.random.default_rng(_sub_seed(scene_seed, k, 5)))
            extra = WIDER_SEARCH if pose is None else {"camera_pose": cloud.camera_pose}
            again = {**plan, **extra, "fallback": 1}
            result, wider = planner.plan(cloud.points, min_score=policy.min_score, **again), True
            g = result.grasps
            if len(g) == 0 and result.fallback is not None and len(result.fallback):
                g, fallback = result.fallback, True
        else:  # below-cut, or look-again with nothing cut by the border
            # nothing passed the cut: the best grasp below it is still the model's best
            # guess, and its trial is the data the model lacks there
            result, fallback = planner.plan(cloud.points, min_score=0.0, **plan), True
            g = result.grasps
    t2 = time.perf_counter()
    plate.ranking = result.models["ranking"] or ""
    timing = {
        "plan_ms": (t2 - t1) * 1e3,
        "render_ms": (t1 - t0) * 1e3,
        "num_points": len(cloud.points),
    }
    if len(g) == 0:
        why = no_grasp_stage(result.counts)  # the last plan's (the fallback's, if it ran)
        return Attempt(
            plate_index, k, -1, False, False, "no_grasp", wider=wider, why=why, **timing
        )
    if len(g) > 1:
        pick = int(np.random.default_rng(_sub_seed(scene_seed, k, 4)).integers(len(g)))
        g = g.take(np.array([pick]))
    live_idx = np.flatnonzero(live)
    lab = _target(cloud.points, cloud.labels, np.asarray(g.translation[0], np.float64))
    target = int(live_idx[lab]) if lab >= 0 else -1
    res = run_trial(
        world,
        TrialGrasp.from_rows(g, 0),
        cloud.camera_pose,
        hand,
        np.random.default_rng(_sub_seed(scene_seed, k, 3)),
    )
    if target < 0:
        target = int(res.object_index)  # aimed at the table yet lifted something: credit it
    return Attempt(
        plate=plate_index,
        attempt=k,
        trial=trial_index,
        executed=True,
        success=bool(res.success),
        reason=res.reason,
        fallback=fallback,
        wider=wider,
        why=why,
        target=target,
        held=int(res.object_index),
        target_name=plate.names[target] if target >= 0 else "",
        target_category=plate.categories[target] if target >= 0 else "",
        features=np.asarray(g.features[0], np.float32),
        neighbourhood=_neighbourhood(cloud.points, g, hand),
        a=int(g.angle_index[0]),
        d=int(g.depth_index[0]),
        c=int(g.type_index[0]),
        score=float(g.score[0]),
        sim_time=float(res.sim_time),
        trial_wall_s=float(res.wall_time),
        **timing,
    )


def second_look(result, camera_pose: np.ndarray) -> np.ndarray | None:
    """(4,4) camera → world pose of a second look at the object the image border cuts (the
    plan's ``look_again``, camera frame), the camera moved parallel to the table as a wrist
    camera can (``look_again.look_again_pose``); None when the plan has none."""
    if result.look_again is None:
        return None
    target = camera_pose[:3, :3] @ result.look_again + camera_pose[:3, 3]
    return look_again_pose(camera_pose, target)


#: The planner stage whose survivors ran out, from a plan's ``counts``.
no_grasp_stage = empty_stage


def _neighbourhood(points: np.ndarray, g, hand: Hand) -> np.ndarray:
    """(K,3) raw local points of grasp 0's seed in its angle-0 frame (see ``Attempt``), from
    the rendered cloud (camera frame) within reach of the hand around the grasp point."""
    centre = np.asarray(g.translation[0], np.float64)
    near = points[np.abs(points[:, 0] - centre[0]) < _REACH]  # one cheap pass first
    near = near[np.einsum("ij,ij->i", near - centre, near - centre) < _REACH**2]
    theta = float(g.angle_index[0]) * np.pi / g.features.shape[1]
    frame0 = (
        np.asarray(g.rotation[0], np.float64) @ Rotation.from_rotvec([-theta, 0, 0]).as_matrix()
    )
    return seed_neighbourhoods(near, centre[None], frame0[None], hand.max_width)[0]


_REACH = 0.1  # m: radius of the raw points a neighbourhood is drawn from


def _drop_fallen(world: SimWorld) -> int:
    """Remove live objects that fell off the table (nothing can pick them); returns how many."""
    fallen = np.flatnonzero(~world.removed & (world.lowest_points() < FELL_OFF_Z))
    for i in fallen:
        world.remove(int(i))
    return len(fallen)


# ---------------------------------------------------------------------------------------------
# running plates in worker processes

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_WORKER: dict = {}  # per process: the policy's planner, hand and object pool


def _init_worker(policy: Policy, objects: ObjectSource, max_failures: int = MAX_FAILURES) -> None:
    from multigrasp.models.decision import WEIGHTS_DIR
    from multigrasp.planning.planner import Planner

    weights = policy.weights or WEIGHTS_DIR
    planner = _WORKER.get("planner")
    if planner is None or _WORKER.get("weights") != weights:  # a new one takes seconds
        planner = Planner(weights_dir=weights)
    _WORKER.update(
        weights=weights,
        policy=policy,
        source=objects,
        planner=planner,
        hand=get_hand(policy.hand),
        objects=objects.load(),
        max_failures=int(max_failures),
    )


def _run_plate(seed: int, index: int) -> Plate:
    w = _WORKER
    cats = w["source"].categories
    return clear_plate(
        seed,
        index,
        w["policy"],
        w["planner"],
        w["hand"],
        w["objects"],
        max_failures=w["max_failures"],
        categories=cats,
    )


class _Now:
    """A plate cleared in this process when its result is asked for (the ``workers=1`` path)."""

    def __init__(self, seed: int, index: int):
        self.args = (seed, index)

    def result(self) -> Plate:
        return _run_plate(*self.args)

    def cancel(self) -> bool:
        return True


class PlateRunner:
    """Clears plates of one run (seed, policy, objects) in ``workers`` processes.

    Each worker process builds its own Planner, hand and object pool once. ``workers=1``
    clears plates in this process, lazily, when ``result()`` is called. Processes are spawned,
    not forked: MuJoCo, Open3D and BLAS thread pools are not fork-safe.
    """

    def __init__(
        self,
        seed: int,
        policy: Policy,
        objects: ObjectSource,
        workers: int = 2,
        max_failures: int = MAX_FAILURES,
    ):
        if max_failures < 1:
            raise ValueError("max_failures must be >= 1")
        self.seed, self.policy, self.objects = int(seed), policy, objects
        self.max_failures = int(max_failures)
        self.workers = max(1, int(workers))
        self._pool = None

    def __enter__(self) -> PlateRunner:
        if self.workers > 1:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            # One thread per worker: the workers already fill the cores, and BLAS/OpenMP
            # thread pools on top only oversubscribe them (an idle OpenBLAS server thread
            # spins on the other core). Spawned children read these at start, and the
            # executor spawns them on demand, so the limits hold until ``__exit__``.
            self._saved_env = {k: os.environ.get(k) for k in _THREAD_VARS}
            os.environ.update(dict.fromkeys(_THREAD_VARS, "1"))
            self._pool = ProcessPoolExecutor(
                self.workers,
                mp_context=mp.get_context("spawn"),
                initializer=_init_worker,
                initargs=(self.policy, self.objects, self.max_failures),
            )
        elif (_WORKER.get("policy"), _WORKER.get("source")) != (self.policy, self.objects):
            _init_worker(self.policy, self.objects, self.max_failures)
        else:
            _WORKER["max_failures"] = self.max_failures
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            for k, v in self._saved_env.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    def submit(self, index: int):
        """A future-like with ``result() -> Plate`` for plate ``index``."""
        if self._pool is None:
            return _Now(self.seed, index)
        return self._pool.submit(_run_plate, self.seed, int(index))

    @property
    def window(self) -> int:
        """Plates kept in flight: two per worker, so no worker waits for the parent."""
        return 2 * self.workers
