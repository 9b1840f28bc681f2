"""Close-range views: status counts, type accuracy and grasp error per sensor, from the
results of `doorkit evaluate` runs on a close-range dataset.

    doorkit generate configs/datasets/close_range.yaml --out /tmp/cr
    doorkit evaluate /tmp/cr --out /tmp/cr-eval
    python -m evaluation.benchmarks.bench_close_range /tmp/cr /tmp/cr-eval [/tmp/cr-eval-other ...]

For each results folder (e.g. one run with the code before a change and one after), prints
per sensor and overall: the status counts, the type accuracy over all scans (a scan without
a type counts as wrong) and over the `ok` ones, the median and 90th percentile grasp point
error (m, ok scans with the right type), the rotation centre's distance from the spindle axis
and the predicted spindle axis's angle from the true one (where the results have them), and how often a door axis was reported for a view whose hinge edge
the ground truth says is out of view (it should never be). With two or more results folders, each
later one is compared with the first scan by scan, per sensor (evaluation.paired: McNemar on the
type, Wilcoxon on the grasp error, scene-bootstrap intervals of the difference).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from evaluation.paired import compare_runs
from toolkit.io.dataset import read_manifest

STATUSES = ("ok", "no_door", "no_handle", "unknown_handle", "error")


def summarise(df: pd.DataFrame) -> str:
    counts = " ".join(f"{s} {int((df['status'] == s).sum())}" for s in STATUSES)
    right = df["pred_type"] == df["gt_type"]
    ok = df["status"] == "ok"
    grasp = df.loc[ok & right, "err_grasp_point"].dropna().to_numpy()
    g = f"grasp median {np.median(grasp) * 1000:.1f} mm p90 {np.percentile(grasp, 90) * 1000:.1f} mm (n={len(grasp)})" \
        if len(grasp) else "grasp -"
    line = f"n={len(df):3d}  {counts}  type acc {right.mean() * 100:5.1f} % (ok: " \
           f"{(right[ok].mean() * 100 if ok.any() else float('nan')):5.1f} %)  {g}"
    if "err_rotation_center_axis_perp" in df:
        perp = df.loc[ok & right, "err_rotation_center_axis_perp"].dropna().to_numpy()
        if len(perp):
            line += f"  spindle-axis distance median {np.median(perp) * 1000:.1f} mm (n={len(perp)})"
    if "err_spindle_axis_deg" in df:
        angle = df.loc[ok & right, "err_spindle_axis_deg"].dropna().to_numpy()
        if len(angle):
            line += f" angle median {np.median(angle):.3f} deg"
    if "hinge_out" in df:
        out = df["hinge_out"] & ok
        axis = df["err_hinge_line_distance"].notna()
        line += f"  axis given with hinge edge out of view {int((out & axis).sum())}/{int(out.sum())}"
    return line


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("results", nargs="+", help="doorkit evaluate output folders")
    args = ap.parse_args()
    manifest = read_manifest(args.dataset)
    cols = ["scan_id", "view_kind"] + [c for c in ("gt.edges_in_view.hinge",) if c in manifest]
    tables = {}
    for folder in args.results:
        df = pd.read_parquet(Path(folder) / "results.parquet").merge(manifest[cols], on="scan_id", how="left")
        tables[folder] = df
        if "gt.edges_in_view.hinge" in df:
            df["hinge_out"] = df["gt.edges_in_view.hinge"].eq(False)
        print(f"{folder}:")
        for sensor, part in df.groupby("sensor"):
            print(f"  {sensor:18s} {summarise(part)}")
        for kind, part in df.groupby("view_kind"):
            print(f"  {kind:18s} {summarise(part)}")
        print(f"  {'all':18s} {summarise(df)}")
    if len(tables) > 1:
        paired(tables)


def paired(tables: dict[str, pd.DataFrame]) -> None:
    """Each later run against the first, scan by scan, per sensor and overall."""
    sensors = sorted(set.intersection(*(set(t["sensor"]) for t in tables.values())))
    for group in sensors + ["all"]:
        part = {k: (t if group == "all" else t[t["sensor"] == group]) for k, t in tables.items()}
        table = compare_runs(part, by_type=False)
        table = table[table["metric"].isin(["accuracy", "err_grasp_point.median"])]
        for r in table.itertuples():
            scale, unit = (100.0, "%") if r.metric == "accuracy" else (1000.0, "mm")
            print(f"  paired {group:6s} {r.metric:24s} n={r.n:3d}  {r.a * scale:6.1f} -> {r.b * scale:6.1f} {unit}  "
                  f"diff {r.diff * scale:+.1f} [{r.diff_ci_low * scale:+.1f}, {r.diff_ci_high * scale:+.1f}]  "
                  f"p {r.p:.3g}  {r.verdict}")


if __name__ == "__main__":
    main()
