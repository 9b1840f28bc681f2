"""Recognition benchmark: the paper's pipeline on the test and test_unseen splits of a dataset,
with a library built from its train split (or given with --library).

    .venv/bin/python -m evaluation.benchmarks.bench_recognition DATASET [--library LIB] [--noise auto|estimate]
        [--sensors S,...] [--every N] [--save SCANS.json] [--paired BEFORE.json]

Prints, per split: detection rate, handle-type accuracy of both recognisers ('vfh_nn', the
paper's chi-square k-NN, and 'combined', the classifier on VFH + scale cues), rotation-centre
and grasp-point 3-D errors (median, 90th percentile, mm) of both parameter rules, hinge-axis
direction error (deg), distance of the true hinge line point at handle height from the
estimated line (mm; see evaluation.errors), hinge-side accuracy (also by true handle type), the
default rule's rotation-centre error by true sub-style (median, scans within 5 mm), the
default recogniser's type errors by true and predicted type, the per-stage median timing
(ms) of the default pipeline in this one process (its total runs from pass-through to
parameters, without the second recogniser that runs only to be compared), the total per 640 x 480
pixels (an organised scan's total in proportion to its image's pixels), with the median ratio
of a scan's total to a fixed reference workload timed between scans (reference_ms: on a shared
machine the times move with the load, the ratio much less), the expected
calibration error of the default recogniser's score (evaluation.calibration) and the median
relative error of the noise estimate's σ at 1.5 m against the sensor's recorded one. Every
figure is printed for the split and then for each depth sensor's scans (the manifest's
`sensor`; "unknown" without one). --noise estimate makes the pipeline estimate the noise on
every scan, as the noise-estimate error needs. --sensors keeps those sensors' scans only, --every N every N-th scene; --save
writes the per-scan records (JSON, keyed by scan id) and --paired compares this run with such a
file scan by scan (evaluation.benchmarks.paired).
"""
from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np
from scipy import ndimage

from evaluation.benchmarks import paired
from evaluation.calibration import reliability
from evaluation.errors import RULES, scan_errors
from evaluation.library_build import build_library, iter_dataset_scans
from evaluation.sensors import noise_fields, sensor_name
from toolkit.perception.door import NoDoorError
from toolkit.perception.handle import NoHandleError
from toolkit.recognition.library import VFHLibrary
from toolkit.recognition.pipeline import STAGES, DoorPipeline, Recognition, load_pipeline_config, too_noisy


def _pct(v, q):
    v = np.asarray([x for x in v if x is not None and np.isfinite(x)])
    return float(np.percentile(v, q)) if len(v) else float("nan")


def _mean(v) -> float:
    return float(np.mean(v)) if len(v) else float("nan")


def with_noise_source(config, source: str | None):
    """config with noise.source set (None: unchanged). A config without a noise section (an older
    pipeline) is returned as it is, with a note."""
    if source is None:
        return config
    if not hasattr(config, "noise"):
        print(f"note: this pipeline has no noise settings; --noise {source} is ignored")
        return config
    return config.model_copy(update={"noise": config.noise.model_copy(update={"source": source})})


VGA_PIXELS = 640 * 480
_REFERENCE_IMAGE = np.random.default_rng(0).random((480, 640), dtype=np.float32)


def reference_ms() -> float:
    """Milliseconds of a fixed numpy workload on a 640 x 480 image (a 5 x 5 box mean by summed
    areas, a sort and a labelling), timed between scans in the same process: the ratio of a scan's
    time to it does not move with what else the machine runs, the scan's time alone does."""
    t = time.perf_counter()
    c = np.cumsum(np.cumsum(_REFERENCE_IMAGE, axis=0), axis=1)
    box = (c[5:, 5:] - c[:-5, 5:] - c[5:, :-5] + c[:-5, :-5]) / 25.0
    np.sort(box, axis=None)
    ndimage.label(box > 0.55)
    return (time.perf_counter() - t) * 1000.0


def evaluate(dataset: str, library: VFHLibrary, config, split: str, sensors=None, every: int = 1) -> dict:
    """The figures of one split (aggregate) plus "scans": one record per scan, which aggregate
    also takes for any subset (a sensor's scans). sensors: only those sensors' scans (None: all);
    every: only every every-th scene of the split, in scene order (all views of a kept scene)."""
    pipes = {m: DoorPipeline(config.model_copy(update={"recognition": config.recognition.model_copy(
        update={"method": m})}), library) for m in ("vfh_nn", "combined")}
    default = pipes[config.recognition.method]
    scans = []
    scenes: dict = {}
    for row, scan in iter_dataset_scans(dataset, (split,), sensors):
        if scenes.setdefault(row["scene_id"], len(scenes)) % every:
            continue
        gt = scan.ground_truth
        true_sigma = row.get("sensor_sigma_1_5m")
        rec = {"scan_id": str(row.get("scan_id")), "split": split, "sensor": sensor_name(row.get("sensor")),
               "gt": gt["type"], "substyle": gt.get("substyle"),
               "true_sigma": float("nan") if true_sigma is None else float(true_sigma)}
        scans.append(rec)
        cloud = scan.cloud()
        t0 = time.perf_counter()
        tm: dict = {}
        try:
            obs = default.observe(cloud, tm)
        except (NoDoorError, NoHandleError) as e:
            rec["status"] = "no_door" if isinstance(e, NoDoorError) else "no_handle"
            rec["hits"] = {m: False for m in pipes}
            continue
        observe_ms = (time.perf_counter() - t0) * 1000
        rec.update(noise_fields(obs))
        if too_noisy(obs, config.noise):
            # As DoorPipeline.run: the handle is lost in the noise, its type is not given.
            rec["status"] = "unknown_handle"
            rec["hits"] = {m: False for m in pipes}
            continue
        rec["status"] = "ok"
        labels = {}
        for m, p in pipes.items():
            t = time.perf_counter()
            labels[m] = p.classify(obs)
            if p is default:
                tm["recognition"] = (time.perf_counter() - t) * 1000
        rec["hits"] = {m: labels[m][0] == gt["type"] for m in pipes}
        label, score, nn = labels[config.recognition.method]
        rec["label"], rec["score"] = label, float(score)
        res = Recognition()
        t = time.perf_counter()
        if label != "unknown":
            default._parameters(obs, label, nn, res)
        tm["parameters"] = (time.perf_counter() - t) * 1000
        # The default pipeline's own time: the other recogniser runs here only to be compared.
        tm["total"] = observe_ms + tm["recognition"] + tm["parameters"]
        if cloud.image_shape is not None:
            # The speed target is per 640 x 480 scan; other resolutions in proportion to their pixels.
            tm["total_per_vga"] = tm["total"] * VGA_PIXELS / float(np.prod(cloud.image_shape))
        tm["reference"] = reference_ms()
        rec["timing"] = tm
        if label != "unknown":
            rec["errors"] = scan_errors(gt, res)
    return dict(aggregate(scans), scans=scans)


def aggregate(scans: list[dict]) -> dict:
    """The benchmark's figures over per-scan records (see evaluate)."""
    acc = defaultdict(list)
    err = defaultdict(list)
    timing = defaultdict(list)
    status = defaultdict(int)
    confusions = defaultdict(int)  # (true, predicted) of the default recogniser's errors
    side_by_type = defaultdict(list)
    rc_by_substyle = defaultdict(list)  # default rule's rotation-centre errors (m)
    scores, right, noise_rel = [], [], []
    for s in scans:
        status[s["status"]] += 1
        for m, hit in s["hits"].items():
            acc[m].append(hit)
        if s["status"] != "ok":
            continue
        for k, v in s["timing"].items():
            timing[k].append(v)
        if s["label"] != s["gt"]:
            confusions[(s["gt"], s["label"])] += 1
        est, true = s.get("noise_sigma_1_5m", np.nan), s["true_sigma"]
        if s.get("noise_source") == "estimate" and np.isfinite(est) and np.isfinite(true) and true > 0:
            noise_rel.append(abs(est / true - 1.0))
        if s["label"] == "unknown":
            continue
        scores.append(s["score"])
        right.append(s["label"] == s["gt"])
        e = s["errors"]
        for rule in RULES:
            if np.isfinite(e[f"err_rotation_center_{rule}"]):
                err[f"rc_{rule}"].append(e[f"err_rotation_center_{rule}"])
            err[f"gp_{rule}"].append(e[f"err_grasp_point_{rule}"])
        err["side"].append(bool(e["hinge_side_correct"]))
        side_by_type[s["gt"]].append(bool(e["hinge_side_correct"]))
        for part in ("perp", "along"):
            # The rotation centre of a rotatable handle against its true spindle axis.
            v = e.get(f"err_rotation_center_axis_{part}")
            if v is not None and np.isfinite(v):
                err[f"rc_axis_{part}"].append(v)
        if np.isfinite(e["err_rotation_center"]):
            rc_by_substyle[f'{s["gt"]}/{s.get("substyle")}'].append(e["err_rotation_center"])
        if np.isfinite(e["err_hinge_direction_deg"]):
            err["hinge_deg"].append(e["err_hinge_direction_deg"])
        # A scan without an estimated axis counts as infinitely far off in the percentiles.
        hm = e["err_hinge_line_distance"]
        err["hinge_mm"].append(1000 * hm if np.isfinite(hm) else np.inf)
    return {"n": len(scans), "acc": acc, "err": err, "timing": timing, "status": dict(status),
            "confusions": dict(confusions), "side_by_type": dict(side_by_type),
            "rc_by_substyle": dict(rc_by_substyle), "calibration": reliability(scores, right),
            "noise_rel": noise_rel}


def report(split: str, r: dict) -> None:
    print(f"\n== {split}: {r['n']} scans; status {r['status']}")
    for m, v in r["acc"].items():
        print(f"  type accuracy {m:9s}: {100 * _mean(v):6.2f} %")
    e = r["err"]
    for key, name in (("rc", "rotation centre"), ("gp", "grasp point")):
        for rule in ("paper", "template"):
            v = 1000 * np.asarray(e.get(f"{key}_{rule}", []))
            print(f"  {name:15s} {rule:8s}: median {_pct(v, 50):7.1f} mm  p90 {_pct(v, 90):7.1f} mm  (n={len(v)})")
    perp, along = (1000 * np.asarray(e.get(f"rc_axis_{k}", [])) for k in ("perp", "along"))
    print(f"  rotation centre to the true spindle axis (default rule): perpendicular median {_pct(perp, 50):.1f} mm  "
          f"p90 {_pct(perp, 90):.1f} mm, along it median {_pct(np.abs(along), 50):.1f} mm  (n={len(perp)})")
    print(f"  hinge direction error: median {_pct(e['hinge_deg'], 50):.2f} deg  p90 {_pct(e['hinge_deg'], 90):.2f} deg")
    # Percentiles of the hinge line distance keep the infinite ones (no axis estimated).
    hm = np.asarray(e["hinge_mm"]) if len(e["hinge_mm"]) else np.array([np.nan])
    print(f"  hinge line distance at handle height: median {np.median(hm):.1f} mm  p90 {np.percentile(hm, 90):.1f} mm")
    print(f"  hinge side accuracy: {100 * _mean(e['side']):.2f} %  (by true type: "
          + ", ".join(f"{t} {100 * np.mean(v):.1f}" for t, v in sorted(r["side_by_type"].items())) + ")")
    print("  rotation centre (default rule) by true sub-style: " + ", ".join(
        f"{k} median {1000 * np.median(v):.1f} mm, {np.sum(np.asarray(v) <= 0.005)}/{len(v)} within 5 mm"
        for k, v in sorted(r["rc_by_substyle"].items())))
    worst = sorted(r["confusions"].items(), key=lambda kv: -kv[1])
    print("  type errors (true -> predicted): " + (", ".join(f"{t} -> {p} {k}" for (t, p), k in worst) or "none"))
    print("  median timing (ms): " + "  ".join(f"{k} {np.median(r['timing'][k]):.1f}"
                                               for k in STAGES + ("total",) if k in r["timing"]))
    if r["timing"].get("total_per_vga"):
        print(f"  total per 640 x 480 pixels (total x 307200 / the scan's image pixels): median "
              f"{np.median(r['timing']['total_per_vga']):.1f} ms")
    if r["timing"].get("reference"):
        ratio = np.asarray(r["timing"]["total"]) / np.asarray(r["timing"]["reference"])
        print(f"  same-process reference workload (reference_ms): median {np.median(r['timing']['reference']):.1f} ms; "
              f"scan total / reference: median {np.median(ratio):.1f}")
        if r["timing"].get("total_per_vga") and len(r["timing"]["total_per_vga"]) == len(ratio):
            vga = np.asarray(r["timing"]["total_per_vga"]) / np.asarray(r["timing"]["reference"])
            print(f"  total per 640 x 480 pixels / reference: median {np.median(vga):.1f}")
    cal = r["calibration"]
    ece = "—" if cal["ece"] is None else f"{100 * cal['ece']:.1f} %"
    print(f"  score calibration (default recogniser, recognised scans): ECE {ece} (n={cal['n']}, "
          f"{cal['n_bins']} bins)")
    v = r["noise_rel"]
    print(f"  noise estimate |sigma_est/sigma_true - 1| at 1.5 m: median {100 * _pct(v, 50):.1f} %  "
          f"p90 {100 * _pct(v, 90):.1f} %  (n={len(v)} scans with an estimate and a recorded sigma)")


def report_by_sensor(split: str, r: dict) -> None:
    """The split's figures (report), then the same for each sensor's scans."""
    report(split, r)
    names = sorted({s["sensor"] for s in r["scans"]})
    for name in names:
        report(f"{split} / sensor {name}", aggregate([s for s in r["scans"] if s["sensor"] == name]))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--library", default=None, help="library .npz (default: build from the train split)")
    ap.add_argument("--config", default=None)
    ap.add_argument("--splits", default="test,test_unseen")
    ap.add_argument("--noise", choices=("auto", "estimate"), default=None,
                    help="where the depth noise comes from (pipeline noise.source; default: the config's). "
                         "'estimate' measures it on every scan even where the scan records its sensor, "
                         "which is what the noise-estimate error needs")
    ap.add_argument("--sensors", default=None, help="comma-separated sensor names: only their scans")
    ap.add_argument("--every", type=int, default=1, help="only every N-th scene of each split (a paired subsample)")
    ap.add_argument("--save", default=None, help="write the per-scan records to this JSON file")
    ap.add_argument("--paired", default=None, help="a --save file of another run: compare scan by scan")
    args = ap.parse_args(argv)
    cfg = with_noise_source(load_pipeline_config(args.config), args.noise)
    if args.library:
        lib = VFHLibrary.load(args.library)
    else:
        t = time.perf_counter()
        lib = build_library(args.dataset, "train", cfg)
        print(f"library: {len(lib)} entries from train in {time.perf_counter() - t:.0f} s")
    noise = getattr(getattr(cfg, "noise", None), "source", None)
    print(f"dataset {args.dataset}; library {lib.summary()}; default recogniser "
          f"{cfg.recognition.method}, default rule {cfg.parameters.rule}"
          + (f", noise source {noise}" if noise else ""))
    sensors = None if args.sensors is None else args.sensors.split(",")
    records = []
    for split in args.splits.split(","):
        r = evaluate(args.dataset, lib, cfg, split, sensors, max(1, args.every))
        report_by_sensor(split, r)
        records += r["scans"]
    if args.save:
        paired.save_records(args.save, records)
    if args.paired:
        paired.report(paired.load_records(args.paired), records)


if __name__ == "__main__":
    main()
