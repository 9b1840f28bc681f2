"""Door-opening trials: success with perception and with the oracle over N scenes of a
dataset, per handle type and opening, and the real-time factor (simulated / wall time per
trial, one process, i.e. one core; with and without the perception pipeline's time), over
the trials that executed a plan.

    .venv/bin/python -m evaluation.benchmarks.bench_trials [DATASET] [--count N] [--out DIR] [--seed S]
"""
from __future__ import annotations

import argparse
import os
import tempfile

import numpy as np


def main(argv=None) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", nargs="?", default="datasets/standard")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=None, help="keep trials.parquet and the report here (resumable)")
    ap.add_argument("--seed", type=int, default=0, help="start pose and sensor noise seed")
    args = ap.parse_args(argv)
    from toolkit.trials.batch import report, run_batch, wilson
    out = args.out or tempfile.mkdtemp(prefix="bench_trials_")
    df = run_batch(args.dataset, args.count, out, workers=args.workers, both=True, seed=args.seed, progress=None)
    rep = report(df)
    print(f"dataset {args.dataset}, {args.count} scenes, trials in {out}")
    for mode in ("perception", "oracle"):
        r = rep.get(mode)
        if r is None:
            continue
        o = r["overall"]
        lo, hi = o["wilson95"]
        print(f"{mode:<10} success {o['success']}/{o['n']} = {100 * o['rate']:.1f} % (95 % CI {100 * lo:.1f}-{100 * hi:.1f})")
        for t, v in r.get("handle_type", {}).items():
            print(f"    {t:<12} {v['success']}/{v['n']} = {100 * v['rate']:.1f} %")
        for o_, v in r.get("opening", {}).items():
            print(f"    {o_:<12} {v['success']}/{v['n']} = {100 * v['rate']:.1f} %")
        sub = df[df.oracle.astype(bool) == (mode == "oracle")]
        if {"handle_type", "opening"} <= set(sub.columns):
            for (t, o_), g in sub.groupby(["handle_type", "opening"]):
                print(f"    {t + ' ' + o_:<17} {int(g.success.sum())}/{len(g)} = {100 * g.success.mean():.1f} %")
        print("    causes: " + (", ".join(f"{k} {v}" for k, v in r["causes"].items()) or "none"))
        if "constraint_used" in r:
            c = r["constraint_used"]
            w, wo = c["success_with"], c["success_without"]
            print(f"    contact-gated constraint used in {c['trials']} of {o['n']} trials "
                  f"(success with {w['success']}/{w['n']}, without {wo['success']}/{wo['n']})")
    # Trials that executed a plan: one that stops at perception has simulated no more than
    # the drive to its second look, against the fixed cost of building the scene.
    ok = df[df.wall_time.notna() & (df.sim_time > 0) & (df.n_steps.fillna(0) > 0)]
    if len(ok):
        rtf = (ok.sim_time / ok.wall_time).to_numpy(float)
        print(f"real-time factor (sim/wall per trial, one core): median {np.median(rtf):.1f}, "
              f"min {rtf.min():.1f}, mean sim {ok.sim_time.mean():.1f} s, mean wall {ok.wall_time.mean():.1f} s")
        if "perception_time" in ok:
            # The simulation alone: the trial's wall time less the perception pipeline's.
            sim = (ok.sim_time / (ok.wall_time - ok.perception_time.fillna(0.0))).to_numpy(float)
            print(f"simulation only (wall time less perception): median {np.median(sim):.1f}, min {sim.min():.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
