"""Closed-loop grasp success in simulation: explore vs. decision models vs. the two-finger
baseline, and the representation ablation (issues 4 and 5).

Trains, into a temporary folder and with the shipped model's recipe (hidden width, seed), the
decision model on the representation (500 trials and all training trials), on raw points (the
ablation) and on both side by side; then runs ``multigrasp sim bench`` on the same plates
(seed ``--seed``; the training sets came from other seeds, so every object is unseen) for

* explore (the data-collection policy), two-finger (parallel jaw, best antipodal grasp);
* repr-500 and repr-4500: the angle-shared decision model on the representation;
* points-4500: the same decision model fed raw neighbourhoods (the paper's ablation);
* both-4500: the representation and the point embedding side by side (the shipped recipe);
* both-pooled: the same on the exploration trials plus the on-policy ones
  (``sim collect --policy model``; one round of DAgger);

on the mixed builtin set and on the adversarial category alone, and writes the
``sim_success`` section of bench/RESULTS.md.

Usage: python bench/sim_success.py [--trials models/data/inspire-explore.db]
       [--on-policy models/data/inspire-onpolicy.db] [--scenes 30] [--adversarial-scenes 15]
       [--seed 0] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import table, write_section  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "models" / "weights"
CLI = [sys.executable, "-m", "multigrasp.cli"]


def _train(trials: list[str], out: Path, *extra: str) -> dict:
    cmd = [*CLI, "train", "--trials", *trials, "--hand", "inspire", "--no-progress",
           "--out", str(out / "inspire"), *extra]  # fmt: skip
    subprocess.run(cmd, check=True)
    return json.loads((out / "inspire" / "model_card.json").read_text())


def _bench(policy: str, args, weights: Path | None, categories: list[str] | None) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        scenes = args.adversarial_scenes if categories else args.scenes
        cmd = [*CLI, "sim", "bench", "--policy", policy, "--scenes", str(scenes),
               "--seed", str(args.seed), "--workers", str(args.workers),
               "--json", str(out)]  # fmt: skip
        if weights is not None:
            cmd += ["--weights", str(weights)]
        if categories:
            cmd += ["--categories", *categories]
        subprocess.run(cmd, check=True)
        return json.loads(out.read_text())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", default=str(ROOT / "models" / "data" / "inspire-explore.db"))
    ap.add_argument(
        "--on-policy",
        default=str(ROOT / "models" / "data" / "inspire-onpolicy.db"),
        help="on-policy trials (sim collect --policy model) for the pooled variant",
    )
    ap.add_argument("--scenes", type=int, default=30)
    ap.add_argument("--adversarial-scenes", type=int, default=15)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    shipped = json.loads((SHIPPED / "inspire" / "model_card.json").read_text())
    t = shipped["training"]
    recipe = ["--hidden", str(t["hidden"]), "--seed", str(t["seed"])]
    explore, pooled = [args.trials], [args.trials, args.on_policy]
    variants = {  # label -> (stores, train options), each with the shipped model's recipe
        "repr-500": (explore, ["--angle-shared", "--limit", "500"]),
        "repr-4500": (explore, ["--angle-shared"]),
        "points-4500": (explore, ["--input", "points"]),
        "both-4500": (explore, ["--input", "both"]),
        "both-pooled": (pooled, ["--input", "both"]),
    }
    with tempfile.TemporaryDirectory() as tmp:
        runs = [("explore", "explore", None), ("two-finger", "two-finger", None)]
        for label, (stores, extra) in variants.items():
            out = Path(tmp) / label
            card = _train(stores, out, *recipe, *extra)
            same = (card["input"], card["angle_shared"], card["training_data"]["sha256"]) == (
                shipped["input"],
                shipped["angle_shared"],
                shipped["training_data"]["sha256"],
            )
            runs.append((label + (" (shipped)" if same else ""), "model", out))
        mixed = [(lab, _bench(pol, args, w, None)) for lab, pol, w in runs]
        adv = [(lab, _bench(pol, args, w, ["adversarial"])) for lab, pol, w in runs]

    head = ["policy", "hand", "ranking", "trials", "successes", "success %",
            "picked/objects", "attempts w/o grasp", "picks/h (sim)", "plan ms median",
            "trials/s per worker"]  # fmt: skip

    def rows(res):
        return [
            [lab, r["hand"], r["ranking"], r["trials"], r["successes"], 100.0 * r["success_rate"],
             f"{r['picked']}/{r['objects_total']}", r["no_grasp"], r["picks_per_hour"],
             r["plan_ms_median"], f"{r['trials_per_s_per_worker']:.2f}"]
            for lab, r in res
        ]  # fmt: skip

    cats = sorted({c for _, r in mixed for c in r["per_category"]})
    cat_rows = [
        [c] + [
            f"{100 * r['per_category'][c]['success_rate']:.0f} % "
            f"({r['per_category'][c]['successes']}/{r['per_category'][c]['trials']})"
            if c in r["per_category"] else "–"
            for _, r in mixed
        ]
        for c in cats
    ]  # fmt: skip
    outcomes = "; ".join(
        f"{lab}: " + ", ".join(f"{k} {v}" for k, v in r["reasons"].items()) for lab, r in mixed
    )
    body = "\n\n".join(
        [
            f"**Mixed builtin set** ({args.scenes} plates, seed {args.seed}, 1–12 objects each, "
            "all six categories):",
            table(head, rows(mixed)),
            "Success per category of the target object (mixed set):",
            table(["category", *(lab for lab, _ in mixed)], cat_rows),
            f"**Adversarial category only** ({args.adversarial_scenes} plates, seed {args.seed}):",
            table(head, rows(adv)),
            "Every policy sees the same plates, cleared until empty or 3 failures in a row. The "
            "decision models were trained on trials collected on other seeds' plates (procedural "
            "objects: every object here is unseen). repr-N: the angle-shared decision model on "
            "the representation, trained on N trials (500: a seeded subset); points-4500: the "
            "same decision model behind a PointNet over the seed's raw neighbourhood (the paper's"
            " ablation), trained on the same trials; both-4500: the representation and that "
            "point embedding side by side; both-pooled: the same on the 4500 plus the on-policy "
            "trials (`sim collect --policy model`, collected with the shipped points model and "
            "the planner of commit 8efeab6, before the antipodal floor and the lever-arm weight); "
            '"(shipped)" marks the variant whose card '
            "matches `models/weights/inspire`. Success = executed trials that lift the object 0.2"
            " m and keep it through a 1 s shaken hold. Picks/h count simulated trial time plus "
            "2.24 s per attempt of unsimulated arm motion (the paper's grasp-and-place); planning"
            " is not added. "
            f"Trials/s per worker is wall clock over {args.workers} worker processes, including "
            "rendering, planning, physics and settling. Outcomes "
            f"(mixed) — {outcomes}.",
        ]
    )
    write_section("sim_success", body)


if __name__ == "__main__":
    main()
