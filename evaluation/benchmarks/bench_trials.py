"""Door-opening trials: friction-only holding (the reported figure) and the constraint hold
(an ablation, reported apart) on the same scenes, with perception and/or the oracle:
success with scene-bootstrap and Wilson 95 % intervals, per handle type and opening, the first broken
success criterion, slips per trial, simulated time to open, the largest forces held on the
fingers and on the fixed surroundings, and the real-time factor
(simulated / wall time per trial, one process, i.e. one core).

    .venv/bin/python -m evaluation.benchmarks.bench_trials [DATASET] [--count N] [--out DIR]
        [--seed S] [--holds contact,constraint] [--modes perception,oracle] [--types lever,knob]

--types keeps the first N scenes of those handle types (lever, knob, pull_handle, push_bar);
--scenes S1,S2 runs those scenes alone (e.g. an earlier run's failures).
--paired DIR compares each hold's trials with those of an earlier run's --out DIR, trial by trial
(same scene, mode and seed): trials opened only before and only now, with the exact McNemar
(sign test) p-value and their scene ids.
"""
from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from evaluation.paired import mcnemar_exact
from evaluation.scene_bootstrap import rate_interval
from toolkit.priors import HANDLE_TYPES
from toolkit.trials.batch import run_batch, scene_ids, wilson

BOOTSTRAP = 2000


def bootstrap_rate(df: pd.DataFrame, rng: np.random.Generator) -> tuple[float, float, float]:
    """Success rate and its 95 % interval, resampling scenes (all trials of a scene together)."""
    return rate_interval(df.success.to_numpy(bool), df.scene_id.to_numpy(), rng, BOOTSTRAP)


def paired_lines(before: pd.DataFrame, after: pd.DataFrame) -> list[str]:
    """Per mode, the trials of both tables (matched by scene, mode and seed) that only one run
    opened: counts, the exact McNemar p-value and the scene ids."""
    key = ["scene_id", "oracle", "seed"]
    both = [t.assign(oracle=t.oracle.astype(bool), seed=t.seed.astype(int))[key + ["success"]]
            for t in (before, after)]
    m = both[0].merge(both[1], on=key, suffixes=("_before", "_after"))
    lines = []
    for oracle, g in m.groupby("oracle"):
        was, now = g.success_before.astype(bool).to_numpy(), g.success_after.astype(bool).to_numpy()
        lost, gained, p = mcnemar_exact(was, now)
        lines.append(f"    {'oracle' if oracle else 'perception'}: {len(g)} trials, opened only now {gained} "
                     f"{sorted(g.scene_id[~was & now])}, only before {lost} {sorted(g.scene_id[was & ~now])}, "
                     f"exact McNemar p {p:.3f}")
    return lines


def _line(label: str, g: pd.DataFrame, rng) -> str:
    r, lo, hi = bootstrap_rate(g, rng)
    tto = g.time_to_open.dropna() if "time_to_open" in g else pd.Series(dtype=float)
    slips = g.slips.fillna(0) if "slips" in g else pd.Series([0] * len(g))
    wl, wh = wilson(int(g.success.sum()), len(g))
    return (f"    {label:<20} {int(g.success.sum())}/{len(g)} = {100 * r:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"
            f" Wilson [{100 * wl:.1f}, {100 * wh:.1f}]"
            f"  slips/trial {slips.mean():.2f}  time to open median "
            + (f"{tto.median():.1f} s (n {len(tto)})" if len(tto) else "-"))


def main(argv=None) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", nargs="?", default="datasets/standard")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=None, help="keep trials.parquet and the report here (resumable)")
    ap.add_argument("--seed", type=int, default=0, help="start pose and sensor noise seed")
    ap.add_argument("--holds", default="contact,constraint")
    ap.add_argument("--modes", default="perception,oracle")
    ap.add_argument("--types", default=None, help="comma-separated handle types (default: all)")
    ap.add_argument("--paired", default=None, metavar="DIR",
                    help="an earlier run's --out: compare with its trials, trial by trial")
    ap.add_argument("--scenes", default=None, help="comma-separated scene ids, e.g. an earlier run's failures "
                    "(default: the first --count scenes)")
    args = ap.parse_args(argv)
    types = args.types.split(",") if args.types else None
    if types and set(types) - set(HANDLE_TYPES):
        ap.error(f"--types: unknown handle type(s) {sorted(set(types) - set(HANDLE_TYPES))}, "
                 f"expected some of {','.join(HANDLE_TYPES)}")
    scenes = args.scenes.split(",") if args.scenes else None
    try:
        scene_ids(args.dataset, args.count, types, scenes)
    except ValueError as e:
        ap.error(str(e))
    if args.paired:
        missing = [h for h in args.holds.split(",") if not (Path(args.paired) / h / "trials.parquet").is_file()]
        if missing:
            ap.error(f"--paired {args.paired}: no {missing[0]}/trials.parquet there")
    out = Path(args.out or tempfile.mkdtemp(prefix="bench_trials_"))
    modes = args.modes.split(",")
    rng = np.random.default_rng(0)
    print(f"dataset {args.dataset}, {args.count} scenes" + (f" of types {','.join(types)}" if types else "")
          + f", seed {args.seed}, trials in {out}")
    for hold in args.holds.split(","):
        dfs = [run_batch(args.dataset, args.count, out / hold, workers=args.workers, both=len(modes) == 2,
                         oracle=modes == ["oracle"], seed=args.seed, hold=hold, progress=None,
                         types=types, scenes=scenes)]
        df = pd.concat(dfs)
        df = df[df.seed.astype(int) == args.seed]
        title = "friction-only holding (reported)" if hold == "contact" else "constraint hold (ablation, apart)"
        print(f"== {title}")
        for oracle, sub in df.groupby(df.oracle.astype(bool)):
            print(f"  {'oracle' if oracle else 'perception'}:")
            print(_line("all", sub, rng))
            for t, g in sub.groupby("handle_type"):
                print(_line(t, g, rng))
            for o, g in sub.groupby("opening"):
                print(_line(o, g, rng))
            ff = sub.first_failed.dropna().value_counts() if "first_failed" in sub else pd.Series(dtype=int)
            print("    first broken criterion: " + (", ".join(f"{k} {v}" for k, v in ff.items()) or "none"))
            causes = sub.cause.dropna().value_counts()
            print("    causes: " + (", ".join(f"{k} {v}" for k, v in causes.items()) or "none"))
            held = [(name, sub[col].dropna()) for name, col in
                    (("finger", "max_finger_force_sustained"), ("robot on floor/wall/frame", "max_static_contact_force"))
                    if col in sub]
            if held:
                print("    largest force held 0.2 s per trial: " + "; ".join(
                    f"{name} median {v.median():.0f} N, max {v.max():.0f} N" for name, v in held if len(v)))
            ok = sub[sub.wall_time.notna() & (sub.sim_time > 0) & (sub.n_steps.fillna(0) > 0)]
            if len(ok):
                rtf = (ok.sim_time / ok.wall_time).to_numpy(float)
                print(f"    real-time factor (sim/wall per trial, one core): median {np.median(rtf):.1f}, "
                      f"mean sim {ok.sim_time.mean():.1f} s")
        if args.paired:
            print(f"  paired with {args.paired}:")
            for line in paired_lines(pd.read_parquet(Path(args.paired) / hold / "trials.parquet"), df):
                print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
