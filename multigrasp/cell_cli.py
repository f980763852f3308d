"""``multigrasp cell run | check | calibrate``: the robot cell from the command line
(docs/design.md §10).

``cell run --config sim --objects DIR --plates N --seed S --server URL --json OUT`` clears
simulated plates through the running service (``sim.cell_run``); on a real cell
``cell run --config FILE --server URL --picks N`` runs N pick cycles, asking before the first
motion unless ``--yes``; ``--dry-run`` plans and prints every motion without sending any;
``--plate-policy`` says what a cycle does when no grasp passes the confidence cut
(``executor.PLATE_POLICIES``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

__all__ = ["register"]


def register(sub) -> None:
    """Add the ``cell`` command group to the CLI's subparsers."""
    cell = sub.add_parser("cell", help="robot cell: run picks, check devices, calibrate")
    csub = cell.add_subparsers(dest="cell_command", required=True)

    run = csub.add_parser("run", help="pick cycles through the service (sim plates or a cell)")
    run.add_argument("--config", required=True, help="cell file path or shipped name (sim, ...)")
    run.add_argument("--server", default="http://127.0.0.1:8080", help="the service's URL")
    run.add_argument("--token", default=None, help="the service's API token")
    run.add_argument("--objects", default=None, help="sim: 'builtin' or a mesh folder")
    run.add_argument("--plates", type=int, default=None, help="sim: plates to clear")
    run.add_argument("--seed", type=int, default=0, help="sim: run seed (plates, noise)")
    run.add_argument("--picks", type=int, default=None, help="real cell: pick cycles to run")
    run.add_argument("--top-k", type=int, default=5, help="grasps asked for per plan")
    # checked in _cmd_run against executor.PLATE_POLICIES: the SDK (httpx) is not imported to
    # build the parser, so every other command runs without it
    run.add_argument("--plate-policy", default="none", metavar="POLICY",
                     help="when no grasp passes the confidence cut: none (stop there), below-cut "
                     "(the best grasp below it), look-again (a wrist camera looks again where "
                     "the image border cuts an object, then as below-cut); "
                     "docs/robots.md")  # fmt: skip
    run.add_argument("--dry-run", action="store_true", help="print motions, send none")
    run.add_argument("--yes", action="store_true", help="no confirmation before moving")
    run.add_argument("--json", default=None, metavar="OUT", help="write the summary here")
    run.add_argument("--quiet", action="store_true", help="no per-attempt lines")
    run.set_defaults(func=_cmd_run)

    chk = csub.add_parser("check", help="connect to each device and print its state")
    chk.add_argument("--config", required=True, help="cell file path or shipped name (sim, ...)")
    chk.set_defaults(func=_cmd_check)

    cal = csub.add_parser(
        "calibrate", help="hand–eye calibration from recorded pairs; writes the cell file"
    )
    cal.add_argument("--config", required=True, help="cell file (written unless --no-write)")
    cal.add_argument(
        "--pairs", required=True,
        help="JSON list of {flange_pose: 4x4 or [x,y,z,rx,ry,rz], board_pose: 4x4} or "
        "{flange_pose, image: PATH, K: 3x3, dist: [...]}",
    )  # fmt: skip
    cal.add_argument(
        "--record",
        type=int,
        default=None,
        metavar="N",
        help="first record N pairs on the cell (freedrive the arm, Enter at each pose) into "
        "--pairs and the images beside it",
    )
    cal.add_argument(
        "--squares",
        type=int,
        nargs=2,
        default=[7, 5],
        metavar=("COLS", "ROWS"),
        help="ChArUco board squares across and down (default 7 5)",
    )
    cal.add_argument("--square", type=float, default=0.04, help="square size (m)")
    cal.add_argument("--marker", type=float, default=0.03, help="marker size (m)")
    cal.add_argument(
        "--dictionary", default="DICT_5X5_100", help="the board's ArUco dictionary (cv2.aruco name)"
    )
    cal.add_argument("--method", default="PARK", help="TSAI, PARK, HORAUD, ANDREFF, DANIILIDIS")
    cal.add_argument("--out", default=None, help="write the updated cell file here instead")
    cal.add_argument("--no-write", action="store_true", help="only print the result")
    cal.set_defaults(func=_cmd_calibrate)


def _err(msg: str) -> int:
    print(f"multigrasp: error: {msg}", file=sys.stderr)
    return 2


def _load(spec: str):
    from multigrasp.client.robots.cell import load_cell

    return load_cell(spec)


def _cmd_run(args) -> int:
    from multigrasp.client import GraspClient
    from multigrasp.client.robots.errors import RobotError
    from multigrasp.client.robots.executor import PLATE_POLICIES

    if args.plate_policy not in PLATE_POLICIES:
        return _err(f"--plate-policy must be one of {', '.join(PLATE_POLICIES)}")
    try:
        cfg = _load(args.config)
    except RobotError as exc:
        return _err(str(exc))
    log = (lambda s: None) if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    with GraspClient(args.server, token=args.token) as client:
        try:
            client.ready()
        except Exception as exc:  # the service is down: say so before touching a robot
            return _err(f"the service at {args.server} is not ready: {exc}")
        if cfg.simulated:
            if args.picks is not None:
                return _err("--picks is for real cells; a simulated cell takes --plates")
            if args.plates is None or args.plates < 1:
                return _err("a simulated cell needs --plates N (>= 1)")
            from multigrasp.sim.cell_run import run_sim_cell

            try:
                summary = run_sim_cell(cfg, client, args.objects or "builtin", args.plates,
                                       args.seed, plate_policy=args.plate_policy,
                                       dry_run=args.dry_run, log=log)  # fmt: skip
            except (ValueError, RobotError) as exc:
                return _err(str(exc))
            _print_summary(summary)
        else:
            if args.objects is not None or args.plates is not None:
                return _err("--objects/--plates are for the simulated cell; use --picks N")
            if args.picks is None or args.picks < 1:
                return _err("a real cell needs --picks N (>= 1)")
            try:
                summary = _run_real(cfg, client, args, log)
            except (ValueError, RobotError) as exc:
                return _err(str(exc))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    return 0


def _ask(text: str) -> bool:
    if not sys.stdin.isatty():
        print(f"{text}\nno terminal to confirm on: pass --yes", file=sys.stderr)
        return False
    return input(f"{text}\nmove? [y/N] ").strip().lower() in ("y", "yes")


def _run_real(cfg, client, args, log) -> dict:
    from collections import Counter

    from multigrasp.client.robots.cell import connect_cell
    from multigrasp.client.robots.errors import SafetyStopError
    from multigrasp.client.robots.executor import GraspExecutor

    confirm = None if (args.yes or args.dry_run or not cfg.safety.confirm) else _ask
    cell = connect_cell(cfg)
    results = []
    try:
        ex = GraspExecutor(cell, client, source="real", dry_run=args.dry_run, confirm=confirm,
                           top_k=args.top_k, plate_policy=args.plate_policy,
                           log=log)  # fmt: skip
        ex.go_home()
        for k in range(args.picks):
            try:
                r = ex.pick(label=f"pick{k}")
            except SafetyStopError as exc:
                log(f"stopped: {exc}")
                results.append(ex.last)
                break
            results.append(r)
            log(f"pick {k}: {r.reason}")
    finally:
        cell.close()
    done = [r for r in results if r.executed]
    succ = sum(r.success for r in done)
    return {
        "cell": cfg.name,
        "picks": len(results),
        "trials": len(done),
        "successes": succ,
        "success_rate": succ / len(done) if done else 0.0,
        "reasons": dict(Counter(r.reason for r in results)),
        "plate_policy": args.plate_policy,
        "below_cut_trials": sum(r.below_cut for r in done),
        "second_looks": sum(r.looked_again for r in results),
        "trial_ids": [r.trial_id for r in done if r.trial_id],
        "dry_run": bool(args.dry_run),
    }


def _print_summary(r: dict) -> None:
    print(
        f"cell {r['cell']}: success {r['success_rate']:.1%} ({r['successes']}/{r['trials']} "
        f"attempts), picked {r['picked']}/{r['objects_total']} on {r['scenes']} plates; "
        f"{r['no_grasp']} attempts without a grasp; recorded {r['recorded']} trials"
    )
    print("outcomes: " + ", ".join(f"{k} {v}" for k, v in r["reasons"].items()))


def _cmd_check(args) -> int:
    from multigrasp.client.robots.cell import connect_cell
    from multigrasp.client.robots.errors import RobotError

    try:
        cfg = _load(args.config)
    except RobotError as exc:
        return _err(str(exc))
    ok = True
    if cfg.simulated:
        from multigrasp.sim.cell import SimCell
        from multigrasp.sim.scenes import make_scene

        sim = SimCell(cfg)
        sim.load(make_scene(seed=0, num_objects=2))  # a small scene: the devices are the point
        devices = {"arm": sim.arm, "hand": sim.hand, "camera": sim.camera}
    else:
        try:
            cell = connect_cell(cfg)
        except RobotError as exc:
            return _err(str(exc))
        devices = {"arm": cell.arm, "hand": cell.hand, "camera": cell.camera}
    for name, dev in devices.items():
        try:
            state = dev.state()
            print(f"{name} ({type(dev).__name__}): {json.dumps(state)}")
        except RobotError as exc:
            ok = False
            print(f"{name} ({type(dev).__name__}): ERROR {exc}")
    try:
        frame = devices["camera"].capture()
        print(f"camera frame: {len(frame.points)} points")
    except RobotError as exc:
        ok = False
        print(f"camera frame: ERROR {exc}")
    if not cfg.simulated:
        cell.close()
    return 0 if ok else 1


def _record_pairs(cfg, path: Path, n: int) -> None:
    """Record ``n`` (flange pose, colour image) pairs on the live cell into ``path``."""
    import cv2
    import numpy as np

    from multigrasp.client.robots.cell import connect_cell

    if not sys.stdin.isatty():
        raise ValueError("--record needs a terminal (Enter at each pose)")
    path.parent.mkdir(parents=True, exist_ok=True)
    cell = connect_cell(cfg)
    pairs, d2c = [], np.eye(4)
    try:
        for i in range(n):
            input(f"pose {i + 1}/{n}: freedrive the arm so the camera sees the board, Enter ")
            frame = cell.camera.capture()
            if frame.color_image is None:
                raise ValueError("the camera gives no colour image to find the board in")
            name = f"calib_{i:02d}.png"
            cv2.imwrite(str(path.parent / name), cv2.cvtColor(frame.color_image,
                                                              cv2.COLOR_RGB2BGR))  # fmt: skip
            d2c = frame.depth_to_color
            pairs.append(
                {
                    "flange_pose": cell.arm.flange_pose().tolist(),
                    "image": name,
                    "K": frame.color_intrinsics.tolist(),
                    "dist": None if frame.distortion is None else frame.distortion.tolist(),
                }
            )
    finally:
        cell.close()
    path.write_text(json.dumps({"pairs": pairs, "depth_to_color": d2c.tolist()}, indent=1))
    print(f"recorded {n} pairs into {path}")


def _matrix(v):
    import numpy as np

    from multigrasp.client.robots.base import from_rotvec_pose

    a = np.asarray(v, np.float64)
    return from_rotvec_pose(a) if a.shape == (6,) else a.reshape(4, 4)


def _cmd_calibrate(args) -> int:
    import numpy as np
    import yaml

    from multigrasp.client.robots.calibration import BoardSpec, detect_board, hand_eye
    from multigrasp.client.robots.cell import PoseSpec
    from multigrasp.client.robots.errors import RobotError

    try:
        cfg = _load(args.config)
        if args.record:
            _record_pairs(cfg, Path(args.pairs), args.record)
        data = json.loads(Path(args.pairs).read_text())
        # {"pairs": [...], "depth_to_color": 4x4} or a bare list of pairs
        pairs = data["pairs"] if isinstance(data, dict) else data
        d2c = np.asarray(data.get("depth_to_color", np.eye(4)), float).reshape(4, 4) if (
            isinstance(data, dict)) else np.eye(4)  # fmt: skip
        spec = BoardSpec(tuple(args.squares), args.square, args.marker, args.dictionary)
        F, B = [], []
        for i, p in enumerate(pairs):
            F.append(_matrix(p["flange_pose"]))
            if "board_pose" in p:
                B.append(_matrix(p["board_pose"]))
            else:
                import cv2

                img = cv2.imread(str(Path(args.pairs).parent / p["image"]), cv2.IMREAD_GRAYSCALE)
                if img is None:
                    raise RobotError(f"pair {i}: cannot read image {p['image']}")
                B.append(detect_board(img, np.asarray(p["K"]), p.get("dist"), spec))
        res = hand_eye(F, B, cfg.camera.mount, args.method)
        # The board is seen in the colour frame, the points come in the depth frame.
        res.transform = res.transform @ d2c
    except (OSError, ValueError, KeyError, RobotError) as exc:
        return _err(f"calibration: {exc}")
    key = "camera_to_flange" if res.mount == "wrist" else "camera_to_base"
    print(f"{key} from {res.n} pairs ({args.method}): residual {res.residual_m * 1000:.2f} mm, "
          f"{np.degrees(res.residual_rad):.2f}°")  # fmt: skip
    print(np.array2string(res.transform, precision=5, suppress_small=True))
    if args.no_write:
        return 0
    setattr(cfg.transforms, key, PoseSpec.of(res.transform))
    out = Path(args.out or cfg.source)
    data = cfg.model_dump(mode="json", exclude_none=True)
    out.write_text(f"# calibrated: {key}, residual {res.residual_m * 1000:.2f} mm\n"
                   + yaml.safe_dump(data, sort_keys=False))  # fmt: skip
    print(f"wrote {key} into {out}")
    return 0
