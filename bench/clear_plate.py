"""Issue 22's acceptance check: what each policy leaves on held-out plates of every builtin
category and of both mesh folders.

Runs ``multigrasp sim bench --policy model --fallback below-cut`` (the shipped plate-level
policy) with each model on

* ``--plates`` plates (default 10) of every builtin category alone (``ALL_CATEGORIES``: the
  six mixed ones and the four of ``CLEARING_CATEGORIES``) and 20 mixed plates, all of the
  **held-out** run seed 31 (no development or tuning ran on it; the plate_policy table's
  plates are its mixed ones);
* folders A and B of ``bench/sim_folder.py`` (30 plates each, seed 5, as in that section);

and writes the ``clear_plate`` section of bench/RESULTS.md: completion, plates cleared,
success per attempt, attempts without a grasp (by the planner stage that ran out,
``clearing.no_grasp_stage``) and picks per hour, per set and model. Each model's results are
kept as JSON under ``--out`` so a rerun only runs what is missing.

Each ``--model LABEL=WEIGHTS[,POLICY]`` is one run: a checkpoint root and the plate-level
policy (``sim.clearing.FALLBACKS``; default ``below-cut``).

Usage: python bench/clear_plate.py --model shipped=models/weights --model new=DIR [--workers 2]
       python bench/clear_plate.py --model below-cut=models/weights \
           --model wider=models/weights,wider
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import table, write_section  # noqa: E402
from sim_folder import folder_a, folder_b, write_folder  # noqa: E402

from multigrasp.sim.bench import bench  # noqa: E402
from multigrasp.sim.objects import ALL_CATEGORIES  # noqa: E402

HELD_OUT_SEED = 31  # fixed before any result was seen; never tuned on


def sets(plates: int, tmp: Path) -> list[tuple[str, dict]]:
    """(label, ``bench`` keyword arguments) of every plate set."""
    out = [("mixed", {"scenes": 20, "seed": HELD_OUT_SEED})]
    out += [
        (c, {"scenes": plates, "seed": HELD_OUT_SEED, "categories": (c,)}) for c in ALL_CATEGORIES
    ]
    for label, meshes in (("folder A", folder_a()), ("folder B", folder_b())):
        folder = write_folder(meshes, tmp / label.replace(" ", "-"))
        out.append((label, {"scenes": 30, "seed": 5, "objects": str(folder)}))
    return out


def run(
    label: str, weights: str, plates: int, workers: int, out: Path, fallback: str = "below-cut"
) -> dict[str, dict]:
    """{set: bench dict} for one model and plate policy, from ``out/<label>.json`` where
    already run."""
    path = out / f"{label}.json"
    done = json.loads(path.read_text()) if path.exists() else {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, kw in sets(plates, Path(tmp)):
            if name in done:
                continue
            r = bench("model", workers=workers, weights=weights, fallback=fallback, **kw)
            r.pop("per_object")
            done[name] = r
            path.write_text(json.dumps(done, indent=1))
            print(
                f"{label} {name}: completion {r['completion']:.1%}, success "
                f"{r['success_rate']:.1%}, {r['picks_per_hour']:.0f} picks/h",
                flush=True,
            )
    return done


def _cell(r: dict) -> str:
    return (
        f"{100 * r['completion']:.0f} % ({r['picked']}/{r['objects_total']}), "
        f"{100 * r['success_rate']:.0f} % ({r['successes']}/{r['trials']})"
    )


def section(results: dict[str, dict[str, dict]], plates: int) -> str:
    labels = list(results)
    names = list(next(iter(results.values())))
    head = ["set"] + [f"{m}: completion, success per attempt" for m in labels]
    rows = [[n] + [_cell(results[m][n]) for m in labels] for n in names]
    head2 = ["set", "run", "plates cleared", "no grasp (stage that ran out)", "fallback ok",
             "found wider ok", "left most", "picks/h", "picks/h robot"]  # fmt: skip
    rows2 = []
    for n in names:
        for m in labels:
            r = results[m][n]
            stages = ", ".join(f"{k} {v}" for k, v in r["no_grasp_stages"].items()) or "0"
            left = ", ".join(f"{k} {v}" for k, v in list(r["left"].items())[:3]) or "none"
            rows2.append([
                n, m, f"{r['cleared_plates']}/{r['scenes']}", f"{r['no_grasp']} ({stages})",
                f"{r['fallback_successes']}/{r['fallback_trials']}",
                f"{r.get('wider_successes', 0)}/{r.get('wider_trials', 0)}", left,
                f"{r['picks_per_hour']:.0f}", f"{r['picks_per_hour_robot']:.0f}",
            ])  # fmt: skip
    tot = []
    for m in labels:
        rs = [results[m][n] for n in names]
        p, o = sum(r["picked"] for r in rs), sum(r["objects_total"] for r in rs)
        s, t = sum(r["successes"] for r in rs), sum(r["trials"] for r in rs)
        tot.append(f"{m}: completion {100 * p / o:.1f} % ({p}/{o}), success {100 * s / t:.1f} % "
                   f"({s}/{t})")  # fmt: skip
    return "\n\n".join(
        [
            "`sim bench --policy model --fallback POLICY` per run (below-cut unless the run "
            "names another: `wider` plans again with 4x the seeds and candidates first); "
            f"builtin plates of the **held-out** seed {HELD_OUT_SEED} (20 mixed, {plates} per "
            "category alone), "
            "folders A and B of `bench/sim_folder.py` (30 plates each, seed 5). Completion: "
            "objects picked / objects on the plates; success: successful trials / executed "
            "trials (fallback trials below the cut included).",
            table(head, rows),
            "All sets: " + "; ".join(tot) + ".",
            table(head2, rows2),
            "No grasp: attempts whose plan (and its below-cut fallback) returned nothing, by "
            "the planner stage that ran out (`collision`: every candidate hit the table, a "
            "neighbour or unseen space). Left most: the objects most often left on the plates. "
            "Picks/h: simulated trial time + 2.24 s per attempt + measured planning (robot: "
            "without planning; the host was shared, so planning times are pessimistic).",
        ]
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", action="append", required=True, metavar="LABEL=WEIGHTS[,POLICY]")
    ap.add_argument("--plates", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="bench/out/clear_plate")
    ap.add_argument("--write", action="store_true", help="write the RESULTS.md section")
    ap.add_argument(
        "--section", default="clear_plate", help="its name (another keeps the models' table)"
    )
    ap.add_argument("--notes", default=None, help="a markdown file appended to the section")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for spec in args.model:
        label, rest = spec.split("=", 1)
        weights, _, fallback = rest.partition(",")
        results[label] = run(
            label, weights, args.plates, args.workers, out, fallback or "below-cut"
        )
    if args.write:
        notes = Path(args.notes).read_text().strip() if args.notes else ""
        write_section(
            args.section, section(results, args.plates) + ("\n\n" + notes if notes else "")
        )


if __name__ == "__main__":
    main()
