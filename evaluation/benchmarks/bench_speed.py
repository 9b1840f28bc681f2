"""Speed of the default pipeline in one process: median CPU milliseconds per scan, per sensor and
per stage, on a fixed sample of a dataset's scans; with --baseline, the same for another checkout
of the repository loaded in the same process, run on the same scans in alternating order, with
the per-scan ratio and a check that both give the same recognitions.

    .venv/bin/python -m evaluation.benchmarks.bench_speed DATASET [--split test] [--per-sensor 20]
        [--baseline REPO_DIR] [--tolerance 1e-6]

CPU time (time.process_time), not wall time: on a shared machine the wall time moves with what
else runs, the process's own CPU time much less (a loaded machine still slows it through shared
caches: compare figures of one run, or the ratio). The stage times are the pipeline's own
timing_ms with its clock set to the process's CPU time. The speed target is per 640 x 480 scan,
other resolutions in proportion to their pixels: "per VGA" is the total x 307200 / the scan's
image pixels. The sample: per sensor, every n-th scan of the split in scan-id order, n chosen
to give --per-sensor scans. --baseline REPO_DIR: a checkout of the repository at another
revision (e.g. `git archive main | tar -x -C DIR`); its toolkit is copied under another package
name into a temporary folder and imported from there. Identity: per scan, the status, type,
hinge side and the score, rotation centre, grasp point and hinge axis within --tolerance (m).
Figures only; nothing here is asserted.
"""
from __future__ import annotations

import argparse
import importlib
import re
import shutil
import sys
import tempfile
import time
import types
from pathlib import Path

import numpy as np

from evaluation.sensors import sensor_labels
from toolkit.io.dataset import read_manifest
from toolkit.io.mcap_scan import iter_scans
from toolkit.recognition import pipeline as current_pipeline

VGA_PIXELS = 640 * 480
EXACT = ("status", "type", "hinge_side")
NUMERIC = ("score", "rotation_center", "grasp_point", "door_axis_point", "door_axis_direction")
BASELINE_PACKAGE = "baseline_toolkit"


def sample_scans(dataset: str, split: str, per_sensor: int) -> list[tuple[str, str, object]]:
    """[(scan id, sensor, PointCloud)] of the sample (see the module docstring), reading only the
    scene files that hold it."""
    m = read_manifest(Path(dataset), (split,))
    m = m.assign(_sensor=sensor_labels(m).to_numpy()).sort_values("scan_id")
    picked = []
    for _, rows in m.groupby("_sensor", sort=True):
        picked.append(rows.iloc[::max(1, len(rows) // per_sensor)][:per_sensor])
    rows = [r for part in picked for r in part.to_dict("records")]
    by_file: dict[str, dict[int, dict]] = {}
    for r in rows:
        by_file.setdefault(r["file"], {})[int(r["view"])] = r
    out = []
    for file, views in sorted(by_file.items()):
        for scan in iter_scans(Path(dataset) / file, set(views)):
            r = views[scan.view]
            out.append((str(r["scan_id"]), str(r["_sensor"]), scan.cloud()))
    return sorted(out)


def load_baseline(repo: str, tmp: str):
    """The pipeline module of the checkout's toolkit, imported as BASELINE_PACKAGE."""
    dst = Path(tmp) / BASELINE_PACKAGE
    shutil.copytree(Path(repo) / "toolkit", dst)
    pattern = re.compile(r"^(\s*)(from|import) toolkit\b", re.M)
    # Its shipped files (default config, library) by its own package name, not the current one's.
    resource = 'resources.files("toolkit")'
    for f in dst.rglob("*.py"):
        text = f.read_text()
        if pattern.search(text) or resource in text:
            text = pattern.sub(rf"\1\2 {BASELINE_PACKAGE}", text)
            f.write_text(text.replace(resource, f'resources.files("{BASELINE_PACKAGE}")'))
    sys.path.insert(0, tmp)
    return importlib.import_module(f"{BASELINE_PACKAGE}.recognition.pipeline")


def cpu_pipeline(module):
    """The module's default DoorPipeline with its default library, its stage clock set to CPU time."""
    module.time = types.SimpleNamespace(perf_counter=time.process_time)
    lib = importlib.import_module(module.__name__.rsplit(".", 1)[0] + ".library")
    return module.DoorPipeline(module.load_pipeline_config(None), lib.VFHLibrary.load(module.DEFAULT_LIBRARY))


def differences(a, b, tolerance: float) -> list[str]:
    """The fields of two Recognitions that differ (numbers by more than tolerance)."""
    out = [k for k in EXACT if getattr(a, k, None) != getattr(b, k, None)]
    for k in NUMERIC:
        x, y = getattr(a, k, None), getattr(b, k, None)
        if (x is None) != (y is None):
            out.append(k)
        elif x is not None and np.max(np.abs(np.asarray(x, float) - np.asarray(y, float))) > tolerance:
            out.append(f"{k} ({np.max(np.abs(np.asarray(x, float) - np.asarray(y, float))):.2g})")
    return out


def timed(pipe, cloud):
    t = time.process_time()
    res = pipe.run(cloud)
    return res, (time.process_time() - t) * 1000.0


def report(runs: dict, scans, stages) -> None:
    for sensor in sorted({s for _, s, _ in scans}):
        idx = [i for i, (_, s, _) in enumerate(scans) if s == sensor]
        per_vga = VGA_PIXELS / float(np.prod(scans[idx[0]][2].image_shape or (480, 640)))
        print(f"\n{sensor}: {len(idx)} scans, {per_vga:.3f} x per VGA")
        for name, recs in runs.items():
            total = np.asarray([recs[i][1] for i in idx])
            print(f"  {name:9s} median CPU ms per scan {np.median(total):7.1f}  per VGA {np.median(total) * per_vga:7.1f}  "
                  + "  ".join(f"{k} {np.nanmedian([recs[i][0].timing_ms.get(k, np.nan) for i in idx]):.1f}"
                              for k in stages))
        if len(runs) == 2:
            (_, a), (_, b) = runs.items()
            ratio = [b[i][1] / a[i][1] for i in idx]
            print(f"  median per-scan ratio current / baseline: {np.median(ratio):.3f}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--split", default="test")
    ap.add_argument("--per-sensor", type=int, default=20)
    ap.add_argument("--baseline", default=None, help="a checkout of the repository to compare with")
    ap.add_argument("--tolerance", type=float, default=1e-6)
    args = ap.parse_args(argv)
    scans = sample_scans(args.dataset, args.split, args.per_sensor)
    with tempfile.TemporaryDirectory(prefix="bench-speed-") as tmp:
        pipes = {}
        if args.baseline:
            pipes["baseline"] = cpu_pipeline(load_baseline(args.baseline, tmp))
        pipes["current"] = cpu_pipeline(current_pipeline)
        for p in pipes.values():  # warm-up: imports and per-process caches
            for _, _, cloud in scans[:3]:
                p.run(cloud)
        runs = {name: [] for name in pipes}
        for i, (_, _, cloud) in enumerate(scans):
            for name in (list(pipes) if i % 2 == 0 else list(pipes)[::-1]):
                runs[name].append(timed(pipes[name], cloud))
    print(f"dataset {args.dataset}, split {args.split}: {len(scans)} scans; CPU time of this process")
    report(runs, scans, current_pipeline.STAGES)
    if args.baseline:
        diff = [(scans[i][0], d) for i, d in enumerate(differences(a[0], b[0], args.tolerance)
                                                         for a, b in zip(runs["baseline"], runs["current"])) if d]
        print(f"\nidentity (status, type, side; score, rotation centre, grasp point, hinge axis within "
              f"{args.tolerance:g}): {len(scans) - len(diff)}/{len(scans)} scans identical")
        for sid, d in diff:
            print(f"  {sid}: {', '.join(d)}")


if __name__ == "__main__":
    main()
