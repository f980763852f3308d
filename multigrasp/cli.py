"""The `multigrasp` command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from multigrasp import healthcheck
from multigrasp.cell_cli import register as register_cell
from multigrasp.errors import MultigraspError

_OBJECTS_HELP = "'builtin' or a folder of meshes (OBJ, STL, PLY, OFF, GLB, glTF) and URDFs"


def _floats(text: str, n: int, what: str) -> list[float]:
    vals = [float(v) for v in text.replace(",", " ").split()]
    if len(vals) != n:
        raise argparse.ArgumentTypeError(f"{what} needs {n} numbers, got {len(vals)}")
    return vals


def _pose_arg(text: str) -> np.ndarray:
    """A camera pose: a .npy/.json file holding a 4×4 matrix, or 16 numbers (row-major)."""
    p = Path(text)
    if p.suffix == ".npy" and p.is_file():
        return np.load(p, allow_pickle=False)
    if p.suffix == ".json" and p.is_file():
        # A bare 4×4 or an object holding one: the sidecar `sim render` writes.
        data = json.loads(p.read_text())
        if isinstance(data, dict):
            if "camera_pose" not in data:
                raise argparse.ArgumentTypeError(f"{p} has no 'camera_pose' key")
            data = data["camera_pose"]
        pose = np.asarray(data, np.float64)
        if pose.shape != (4, 4):
            raise argparse.ArgumentTypeError(f"{p}: camera pose must be 4×4, got {pose.shape}")
        return pose
    return np.asarray(_floats(text, 16, "--camera-pose"), np.float64).reshape(4, 4)


def _workspace_arg(text: str) -> dict:
    v = _floats(text, 6, "--workspace")
    return {"min": v[:3], "max": v[3:]}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="multigrasp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    plan = sub.add_parser("plan", help="plan grasps on one point cloud file")
    plan.add_argument("cloud", help="point cloud: .ply, .pcd or .npy (N×3, metres, camera frame)")
    _add_plan_flags(plan)
    plan.add_argument("--json", action="store_true", help="print the API response body")
    plan.add_argument(
        "--html",
        default=None,
        metavar="OUT.html",
        help="also write the plan as one standalone viewer page (cloud, hands, ranked list)",
    )
    plan.set_defaults(func=_cmd_plan)
    _add_service_commands(sub)
    _add_sim_commands(sub)
    _add_training_commands(sub)
    healthcheck.register(sub)
    register_cell(sub)
    return parser


def _add_service_commands(sub) -> None:
    """`serve`, `openapi` and `trials export`."""
    serve = sub.add_parser("serve", help="run the HTTP service (settings: MULTIGRASP_* env)")
    serve.add_argument("--host", default=None, help="bind address (default 127.0.0.1)")
    serve.add_argument("--port", type=int, default=None, help="TCP port (default 8080)")
    serve.add_argument("--workers", type=int, default=None, help="uvicorn worker processes")
    serve.add_argument("--log-level", default=None, help="critical|error|warning|info|debug")
    serve.set_defaults(func=_cmd_serve)

    openapi = sub.add_parser("openapi", help="write the service's OpenAPI document (YAML)")
    openapi.add_argument("--out", default="openapi.yaml", help="output file, '-' for stdout")
    openapi.set_defaults(func=_cmd_openapi)

    trials = sub.add_parser("trials", help="the trial store")
    tsub = trials.add_subparsers(dest="trials_command", required=True)
    export = tsub.add_parser("export", help="export trials to .npz or .parquet (needs pyarrow)")
    export.add_argument("--db", required=True, help="the trial store (data/trials.sqlite)")
    export.add_argument("--out", required=True, help="FILE.npz or FILE.parquet")
    export.add_argument("--hand", default=None, help="only this hand's trials")
    export.set_defaults(func=_cmd_trials_export)


def _add_sim_commands(sub) -> None:
    """`sim collect` and `sim bench` (closed-loop runs in MuJoCo, planner in-process)."""
    simp = sub.add_parser("sim", help="simulated grasp trials")
    ssub = simp.add_subparsers(dest="sim_command", required=True)
    col = ssub.add_parser(
        "collect", help="collect exploration trials into a trial store (resumable)"
    )
    col.add_argument("--trials", type=int, required=True, help="trials to reach in the store")
    col.add_argument("--seed", type=int, default=0, help="run seed (same seed, same trials)")
    col.add_argument("--out", required=True, help="SQLite trial store, e.g. trials.db")
    col.add_argument("--hand", default="inspire", help="shipped hand profile")
    col.add_argument("--objects", default="builtin", help=_OBJECTS_HELP)
    col.add_argument("--workers", type=int, default=2, help="processes clearing plates")
    col.add_argument(
        "--policy",
        choices=["explore", "model", "uncertain"],
        default="explore",
        help="explore: the paper's (random type); model: on-policy, the decision model's top 5; "
        "uncertain: explore with each seed's type drawn by the model's uncertainty p(1-p)",
    )
    col.add_argument(
        "--weights",
        default=None,
        metavar="DIR",
        help="checkpoint root for --policy model|uncertain (DIR/<hand>/), default the shipped "
        "weights",
    )
    col.add_argument(
        "--categories", nargs="+", default=None, help="builtin categories only, e.g. bottle open"
    )
    col.add_argument("--no-progress", action="store_true", help="no progress bar")
    col.set_defaults(func=_cmd_sim_collect)

    ben = ssub.add_parser("bench", help="clear N plates with a policy and report success")
    ben.add_argument(
        "--policy",
        choices=["model", "explore", "two-finger"],
        default="model",
        help="model: the shipped decision model (exploit); explore: the paper's data-collection "
        "policy; two-finger: the parallel-jaw baseline",
    )
    ben.add_argument("--objects", default="builtin", help=_OBJECTS_HELP)
    ben.add_argument(
        "--scenes", "--plates", dest="scenes", type=int, default=10, help="plates to clear"
    )
    ben.add_argument("--seed", type=int, default=0, help="run seed (same seed, same plates)")
    ben.add_argument("--workers", type=int, default=2, help="processes clearing plates")
    ben.add_argument(
        "--weights",
        default=None,
        metavar="DIR",
        help="checkpoint root for the model policy (DIR/<hand>/), default the shipped weights",
    )
    ben.add_argument(
        "--categories", nargs="+", default=None, help="builtin categories only, e.g. adversarial"
    )
    ben.add_argument(
        "--min-score",
        type=float,
        default=None,
        help="execute only grasps scoring at least this (default: the planner's, 0.5 with a "
        "decision model, 0 with the antipodal prior; 0: always the best)",
    )
    ben.add_argument(
        "--max-failures",
        type=int,
        default=None,
        metavar="N",
        help="stop rule: a plate ends after N attempts in a row without a success (default "
        "sim.clearing.MAX_FAILURES, 3; an attempt without a grasp counts as one)",
    )
    ben.add_argument(
        "--fallback",
        default="none",
        metavar="POLICY",
        help="when no grasp passes the confidence cut: 'none' (execute nothing), 'below-cut' "
        "(execute the best collision-free grasp below it; its trial is marked as a fallback), "
        "'wider' (plan again with 4x the seeds and candidates, then the same) or 'look-again' "
        "(where the image border cuts an object, plan again from a camera moved over it)",
    )
    ben.add_argument(
        "--plan-option",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a plan option for every plan (a field of the plan request, e.g. "
        "centroid_scale=0.04); repeat for several",
    )
    ben.add_argument("--json", default=None, metavar="OUT", help="also write the summary here")
    ben.set_defaults(func=_cmd_sim_bench)
    from multigrasp.cli_handover import register as register_handover

    register_handover(ssub)

    from multigrasp.cli_render import register as register_render

    register_render(ssub)


def _check_objects(objects: str, categories=None) -> bool:
    """Validate ``--objects`` (and ``--categories``) in the parent: a bad folder is an error
    here, not a crash in every worker; files that cannot be objects are listed and skipped."""
    from multigrasp.sim.clearing import ObjectSource

    skipped: list = []
    try:
        ObjectSource(objects, tuple(categories) if categories else None).load(skipped)
        error = None
    except ValueError as exc:
        error = str(exc)
    for path, reason in skipped:
        print(f"multigrasp: skipping {path}: {reason}", file=sys.stderr)
    if error is not None:
        print(f"multigrasp: error: {error}", file=sys.stderr)
    return error is None


def _cmd_sim_collect(args) -> int:
    from multigrasp.sim.collect import collect

    if args.trials < 1:
        print("multigrasp: error: --trials must be >= 1", file=sys.stderr)
        return 2
    if args.weights is not None and (args.policy == "explore" or not Path(args.weights).is_dir()):
        print(
            "multigrasp: error: --weights needs --policy model or uncertain and a directory",
            file=sys.stderr,
        )
        return 2
    if not _check_objects(args.objects, args.categories):
        return 2
    st = collect(
        args.out,
        args.trials,
        seed=args.seed,
        hand=args.hand,
        objects=args.objects,
        workers=args.workers,
        progress=not args.no_progress,
        policy=args.policy,
        weights=args.weights,
        categories=args.categories,
    )
    rate = f"{st.successes / st.seen:.1%}" if st.seen else "n/a"
    print(
        f"{st.trials} trials in {args.out}: {st.written} written, {st.present} already stored; "
        f"success {rate} over {st.seen} cleared; {st.plates_cleared} plates cleared, "
        f"{st.plates_skipped} skipped; {st.trials_per_s:.2f} trials/s",
        file=sys.stderr,
    )
    return 0


def _cmd_sim_bench(args) -> int:
    from multigrasp.sim.bench import bench, format_report, write_json

    if not _check_objects(args.objects, args.categories):
        return 2
    if args.min_score is not None and not 0.0 <= args.min_score <= 1.0:
        print("multigrasp: error: --min-score must be in [0, 1]", file=sys.stderr)
        return 2
    if args.weights is not None and not Path(args.weights).is_dir():
        print(f"multigrasp: error: --weights {args.weights} is not a directory", file=sys.stderr)
        return 2
    from multigrasp.sim.clearing import FALLBACKS, MAX_FAILURES

    max_failures = MAX_FAILURES if args.max_failures is None else args.max_failures
    if max_failures < 1 or args.fallback not in FALLBACKS:
        print(
            f"multigrasp: error: --max-failures must be >= 1 and --fallback one of {FALLBACKS}",
            file=sys.stderr,
        )
        return 2

    try:
        plan_options = _plan_options(args.plan_option)
        r = bench(
            args.policy, scenes=args.scenes, seed=args.seed, objects=args.objects,
            workers=args.workers, weights=args.weights, categories=args.categories,
            min_score=args.min_score, max_failures=max_failures, fallback=args.fallback,
            plan_options=plan_options,
        )  # fmt: skip
    except ValueError as exc:  # a bad --plan-option (InvalidParameterError names it)
        print(f"multigrasp: error: {exc}", file=sys.stderr)
        return 2
    print(format_report(r))
    if args.json:
        write_json(r, args.json)
    return 0


def _plan_options(pairs: list[str]) -> dict:
    """``NAME=VALUE`` strings → plan options, each value read as JSON where it parses
    (numbers, true/false) and as a string otherwise; PlanOptions validates them."""
    out = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise ValueError(f"--plan-option wants NAME=VALUE, got {pair!r}")
        try:
            out[name.strip()] = json.loads(text)
        except json.JSONDecodeError:
            out[name.strip()] = text
    return out


def _cmd_serve(args) -> int:
    import os

    import uvicorn

    from multigrasp.service.settings import Settings

    # The app factory reads its settings from the environment in every worker process.
    for name in ("host", "port", "workers", "log_level"):
        value = getattr(args, name)
        if value is not None:
            os.environ[f"MULTIGRASP_{name.upper()}"] = str(value)
    settings = Settings()
    from multigrasp.service.logs import logging_config

    # On SIGTERM uvicorn stops accepting, lets in-flight requests finish (at most
    # shutdown_timeout_s), then runs the lifespan's shutdown (the planner pool drains).
    uvicorn.run(
        "multigrasp.service.app:create_app",
        factory=True,
        host=settings.host,
        port=settings.port,
        workers=settings.workers,
        log_level=settings.log_level,
        log_config=logging_config(settings.log_level, settings.log_format),
        access_log=False,
        timeout_graceful_shutdown=settings.shutdown_timeout_s,
    )
    return 0


def openapi_yaml() -> str:
    """The app's OpenAPI document as YAML (what `multigrasp openapi` writes)."""
    import yaml

    from multigrasp.service.app import create_app

    doc = create_app().openapi()
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, width=100)


def _cmd_openapi(args) -> int:
    text = openapi_yaml()
    if args.out == "-":
        sys.stdout.write(text)
    else:
        Path(args.out).write_text(text)
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _cmd_trials_export(args) -> int:
    from multigrasp.trials import describe, export, is_url, open_store

    db = args.db if is_url(args.db) else Path(args.db)  # a postgresql:// URL or a file
    if not is_url(db) and not db.is_file():
        print(f"multigrasp: error: no trial store at {db}", file=sys.stderr)
        return 2
    try:
        with open_store(db) as store:
            n = export(store, args.out, hand=args.hand)
    except (RuntimeError, ValueError) as exc:
        print(f"multigrasp: error: {exc}", file=sys.stderr)
        return 2
    print(f"exported {n} trials from {describe(db)} to {args.out}", file=sys.stderr)
    return 0


def _add_training_commands(sub) -> None:
    """`train`, `evaluate` and `learning-curve` (the decision model, docs/design.md §7)."""
    train = sub.add_parser("train", help="train a hand's decision model from the trial store")
    train.add_argument(
        "--trials", required=True, nargs="+", help="the trial store(s) (SQLite; several pool)"
    )
    train.add_argument("--hand", default="inspire", help="shipped hand profile name")
    _add_train_flags(train)
    train.add_argument("--limit", type=int, default=None, help="train on N random trials")
    train.add_argument(
        "--holdout", type=int, default=None, help="held-out trials (500, or 10%% below 1000)"
    )
    train.add_argument("--out", required=True, help="checkpoint directory to write")
    train.set_defaults(func=_cmd_train)

    ev = sub.add_parser("evaluate", help="held-out metrics of a decision-model checkpoint")
    ev.add_argument("--trials", required=True, help="the trial store (SQLite)")
    ev.add_argument("--hand", default="inspire", help="shipped hand profile name")
    ev.add_argument("--checkpoint", required=True, help="folder with model.safetensors + card")
    ev.add_argument(
        "--all", action="store_true", help="every trial of the store, not the card's held-out"
    )
    ev.add_argument("--json", action="store_true", help="print the metrics as JSON")
    ev.set_defaults(func=_cmd_evaluate)

    lc = sub.add_parser("learning-curve", help="held-out accuracy vs. training size")
    lc.add_argument("--trials", required=True, help="the trial store (SQLite)")
    lc.add_argument("--hand", default="inspire", help="shipped hand profile name")
    lc.add_argument("--sizes", type=int, nargs="+", default=None, help="training sizes")
    lc.add_argument("--repeats", type=int, default=3, help="random subsets per size")
    lc.add_argument("--epochs", type=int, default=20, help="training epochs per model")
    lc.add_argument("--seed", type=int, default=0, help="seeds the split, subsets and training")
    lc.add_argument(
        "--holdout", type=int, default=None, help="held-out trials (500, or 10%% below 1000)"
    )
    lc.add_argument("--png", default=None, help="also write the plot here")
    lc.set_defaults(func=_cmd_learning_curve)


def _add_train_flags(train) -> None:
    """The fit's flags, derived from ``models.train.TrainConfig`` (``--seed`` also seeds the
    split and the subset; ``--batch`` is batch_size)."""
    from multigrasp.cli_options import add_model_flags
    from multigrasp.models.train import TrainConfig

    train.set_defaults(train_fields=add_model_flags(
        train, TrainConfig, names={"batch_size": "--batch"}, metavars={"rotate": "K"},
    ))  # fmt: skip


def _cmd_train(args) -> int:
    from pydantic import ValidationError

    from multigrasp.cli_options import model_kwargs
    from multigrasp.models.evaluate import format_metrics
    from multigrasp.models.train import TrainConfig, train

    try:
        cfg = TrainConfig(**model_kwargs(args, args.train_fields))
    except ValidationError as exc:
        for err in exc.errors():
            field = "--" + "-".join(str(p) for p in err["loc"]).replace("_", "-")
            where = f"{field}: " if err["loc"] else ""
            print(f"multigrasp: error: {where}{err['msg'].removeprefix('Value error, ')}",
                  file=sys.stderr)  # fmt: skip
        return 2
    stores = args.trials[0] if len(args.trials) == 1 else args.trials
    report = train(stores, args.hand, cfg, args.out, holdout=args.holdout, limit=args.limit)
    card = report.card
    print(
        f"trained {args.hand} on {card['training_data']['size']} trials in "
        f"{report.fit.seconds:.1f} s (final loss {card['training']['final_loss']:.4f}); "
        f"wrote {report.out}",
        file=sys.stderr,
    )
    if card["metrics"]:
        print(format_metrics(card["metrics"]))
    return 0


def _cmd_evaluate(args) -> int:
    from multigrasp.models.evaluate import dumps, evaluate_checkpoint, format_metrics

    m = evaluate_checkpoint(args.checkpoint, args.trials, args.hand, all_trials=args.all)
    print(dumps(m) if args.json else format_metrics(m))
    return 0


def _cmd_learning_curve(args) -> int:
    from multigrasp.models.evaluate import (
        CURVE_HEADER,
        CURVE_SIZES,
        curve_rows,
        learning_curve,
        markdown_table,
        plot_curve,
    )
    from multigrasp.models.train import TrainConfig

    cfg = TrainConfig(epochs=args.epochs, seed=args.seed, progress=False)
    sizes = tuple(args.sizes) if args.sizes else CURVE_SIZES
    points, info = learning_curve(
        args.trials, args.hand, cfg, sizes=sizes, repeats=args.repeats, holdout=args.holdout
    )
    print(markdown_table(CURVE_HEADER, curve_rows(points)))
    print(
        f"{info['n_train']} training / {info['n_holdout']} held-out trials; held-out base rate "
        f"{100 * info['base_rate']:.1f} %"
    )
    if args.png:
        print(f"wrote {plot_curve(points, args.png, base_rate=info['base_rate'])}", file=sys.stderr)
    return 0


def _hand_spec(text: str):
    p = Path(text)
    return str(p) if p.suffix in (".yaml", ".yml") else text


def _add_plan_flags(plan) -> None:
    """The plan options' flags, derived from ``planning.options.PlanOptions`` (its request
    fields; today's names ``--no-collision`` and ``--geometry`` stay as aliases)."""
    from multigrasp.cli_options import add_model_flags
    from multigrasp.planning.options import LIBRARY_ONLY, PlanOptions

    plan.set_defaults(plan_fields=add_model_flags(
        plan, PlanOptions, exclude=LIBRARY_ONLY,
        parsers={"hand": _hand_spec, "camera_pose": _pose_arg, "workspace": _workspace_arg},
        helps={
            "hand": "hand profile name or YAML path",
            "camera_pose": "4×4 camera→world: .npy/.json file or 16 numbers row-major",
            "workspace": "xmin,ymin,zmin,xmax,ymax,zmax (m; world frame with --camera-pose)",
        },
        aliases={
            "collision_check": [("--no-collision", {"action": "store_false",
                                                    "help": "skip collision checking"})],
            "include_geometry": [("--geometry", {"action": "store_true",
                                                 "help": "include posed collision geometry"})],
        },
    ))  # fmt: skip


def _cmd_plan(args) -> int:
    from multigrasp.cli_options import model_kwargs
    from multigrasp.planning.cloud_io import load_cloud
    from multigrasp.planning.pipeline import Planner
    from multigrasp.planning.response import plan_response

    points, colors = load_cloud(args.cloud)
    result = Planner().plan(points, colors=colors, **model_kwargs(args, args.plan_fields))
    body = plan_response(result, include_geometry=result.options.include_geometry)
    if args.html:
        _write_html(args.html, plan_response(result, include_geometry=True), points, args.cloud)
    if args.json:
        json.dump(body, sys.stdout)
        sys.stdout.write("\n")
        return 0
    print(_table(body))
    return 0


def _write_html(out: str, body: dict, points: np.ndarray, cloud: str) -> None:
    from multigrasp.viewer import standalone_html

    Path(out).write_text(standalone_html(body, points, Path(cloud).name), encoding="utf-8")
    print(f"wrote {out}", file=sys.stderr)


def _table(body: dict) -> str:
    head = f"{'rank':>4}  {'type':<16} {'score':>6} {'width':>7}  {'position (m)':<24}"
    lines = [head + "approach (grasp x axis)"]
    for g in body["grasps"]:
        x, y, z = g["grasp_pose"]["position"]
        ax, ay, az = (row[0] for row in g["grasp_pose"]["rotation"])  # column 0: approach
        lines.append(
            f"{g['rank']:>4}  {g['grasp_type']:<16} {g['score']:6.3f} {g['width']:7.4f}  "
            f"[{x:+.3f} {y:+.3f} {z:+.3f}]  [{ax:+.2f} {ay:+.2f} {az:+.2f}]"
        )
    for d in body.get("diagnostics", []):
        lines.append(f"  {d['message']}")
    t = body["timing_ms"]
    stages = " ".join(f"{k} {v:.0f}" for k, v in t.items() if k != "total")
    lines.append(
        f"hand {body['hand']}, ranking {body['models']['ranking']}; {t['total']:.0f} ms ({stages})"
    )
    return "\n".join(lines)


#: Top-level module → the extra of pyproject.toml that installs it.
_EXTRAS = {
    **dict.fromkeys(("fastapi", "starlette", "uvicorn", "multipart"), "server"),
    "prometheus_client": "server",
    "httpx": "client",
    **dict.fromkeys(("mujoco", "tqdm", "matplotlib", "manifold3d", "rtree", "vhacdx"), "sim"),
    **dict.fromkeys(("serial", "pymodbus"), "robots"),
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["healthcheck"]:  # the container's probe: no torch import
        return healthcheck.main(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except MultigraspError as exc:
        print(f"multigrasp: error ({exc.code}): {exc.detail}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        extra = _EXTRAS.get((exc.name or "").split(".")[0])
        if extra is None:
            raise
        print(
            f"multigrasp: error: `multigrasp {args.command}` needs the {extra!r} extra "
            f"(module {exc.name} is missing): pip install 'multigrasp[{extra}]'",
            file=sys.stderr,
        )
        return 2
    except BrokenPipeError:
        # The reader went away (`multigrasp plan --json | head`): end quietly. Python's own
        # flush of stdout at exit would raise again, so stdout now points at /dev/null.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
