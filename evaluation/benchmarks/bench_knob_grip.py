"""The moment a friction grip turns a knob with, against the moment its return spring asks
at the unlatch angle: oracle trials (friction holding) on the dataset's first knob scenes,
one with the trials' spring (does the door open, how far the knob turned), one with the
knob's spring made stiffer than any grip beats (`--spring`, N·m at full travel), so
that the turn ends where the grip slips and the knob's largest turn q reads the moment
transmitted, spring × q / full travel. Beside it: the Coulomb bound μ ΣN r (the pair's
friction, the pads' summed normal force after closing, the knob's grip radius), the bound
at the data-sheet force (three fingers at the proximal joints' moment, pads at their
centre: toolkit.trials.grip.PROXIMAL_ARM), and what the trials' spring
(toolkit.trials.mechanism.KNOB_SPRING_TORQUE) asks at the unlatch angle.

    .venv/bin/python -m evaluation.benchmarks.bench_knob_grip [DATASET] [--count N] [--spring S] [--workers W]
"""
from __future__ import annotations

import argparse
import os

import numpy as np

from toolkit.robot import gripper, model
from toolkit.runtime.executor import ProcessExecutor
from toolkit.trials.batch import scene_ids
from toolkit.trials.grip import PROXIMAL_ARM
from toolkit.trials.materials import HANDLE_FRICTION
from toolkit.trials.mechanism import KNOB_SPRING_TORQUE


def datasheet_normal_force() -> float:
    """N: the three pads' summed normal force at the proximal joints' data-sheet moment."""
    return len(model.FINGERS) * gripper.effort_limits()["sdh_thumb_proximal"] / PROXIMAL_ARM


def _one(args) -> dict:
    dataset, scene_id, spring = args
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from toolkit.trials.trial import run_trial
    # Imported once the thread count is set: a worker process starts with this module alone.
    opened = run_trial(dataset, scene_id, oracle=True, hold="contact", time_limit=40.0)
    r = run_trial(dataset, scene_id, oracle=True, hold="contact", knob_spring=spring, time_limit=40.0)
    p = r.spec["handle"]["params"]
    closed = next((e["forces"] for e in r.events if e["kind"] == "grasp" and e.get("forces")), None)
    normal = float(sum(closed.values())) if closed else float("nan")
    mu = model.PAD_FRICTION * HANDLE_FRICTION
    return {"scene_id": scene_id, "substyle": p.get("substyle"), "radius": p["grip_radius"],
            "transmitted": spring * max(r.handle_max or 0.0, 0.0) / p["upper_limit"],
            "coulomb": mu * normal * p["grip_radius"], "normal": normal,
            "datasheet": mu * datasheet_normal_force() * p["grip_radius"],
            "needed": KNOB_SPRING_TORQUE * p["unlatch"] / p["upper_limit"],
            "opened": opened.success, "cause": opened.cause,
            "turned": max(opened.handle_max or 0.0, 0.0) / p["unlatch"]}


def main(argv=None) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", nargs="?", default="datasets/standard")
    ap.add_argument("--count", type=int, default=12)
    ap.add_argument("--spring", type=float, default=3.0, help="N·m at full travel: more than any grip beats")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    ids = scene_ids(args.dataset, args.count, ["knob"])
    pool = ProcessExecutor(max(args.workers, 1), None)
    try:
        rows = sorted(pool.imap_unordered(_one, [(args.dataset, s, args.spring) for s in ids]),
                      key=lambda r: r["scene_id"])
    finally:
        pool.shutdown()
    print(f"{len(rows)} knob scenes of {args.dataset}, spring {args.spring:g} N·m at full travel; moments N·m")
    print("(with the trials' spring: the knob's largest turn over its unlatch angle, and the trial's outcome)")
    print(f"{'scene':<10}{'shape':<10}{'r mm':>6}{'ΣN':>7}{'transmitted':>13}{'μΣN r':>8}{'data sheet':>12}{'needed':>8}"
          f"{'turned':>8}  outcome")
    for r in rows:
        print(f"{r['scene_id']:<10}{str(r['substyle']):<10}{1000 * r['radius']:>6.1f}{r['normal']:>7.1f}"
              f"{r['transmitted']:>13.2f}{r['coulomb']:>8.2f}{r['datasheet']:>12.2f}{r['needed']:>8.2f}"
              f"{r['turned']:>8.2f}  {'opened' if r['opened'] else r['cause']}")
    t, c, d, n = (np.array([r[k] for r in rows]) for k in ("transmitted", "coulomb", "datasheet", "needed"))
    print(f"transmitted / μΣN r: median {np.median(t / c):.2f} ({np.min(t / c):.2f}..{np.max(t / c):.2f}); "
          f"transmitted / data-sheet bound: median {np.median(t / d):.2f}")
    opened = np.array([r["opened"] for r in rows])
    print(f"needed above transmitted: {int(np.sum(n > t))}/{len(rows)}; needed above the data-sheet bound: "
          f"{int(np.sum(n > d))}/{len(rows)}; opened with the trials' spring: {int(opened.sum())}/{len(rows)} "
          f"(of those needing less than transmitted: {int(opened[n <= t].sum())}/{int(np.sum(n <= t))})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
