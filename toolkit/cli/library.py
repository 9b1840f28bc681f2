"""`doorkit library build DATASET --out LIB`, `doorkit library calibrate LIB DATASET --out LIB2` and
`doorkit library info LIB`."""
from __future__ import annotations

from .executor_args import add_executor_args, executor_kwargs
from .options import add_input_limits, limits_of
from .progress import progress_bar


def _dataset_options(a, out_help: str, split: str, split_help: str) -> None:
    """The options `library build` and `library calibrate` share."""
    a.add_argument("dataset", help="dataset folder (with manifest.parquet)")
    a.add_argument("--out", required=True, help=out_help)
    a.add_argument("--split", default=split, help=split_help)
    a.add_argument("--config", default=None, help="pipeline config YAML (default configs/pipeline/default.yaml)")
    a.add_argument("--sensor", action="append", default=None, metavar="NAME",
                   help="only scans of this depth sensor (the manifest's sensor column; 'unknown' for a "
                        "dataset without one); repeat for several (default: every sensor)")
    a.add_argument("--force", action="store_true",
                   help="replace an existing --out file even when it is not a library doorkit wrote")
    add_executor_args(a)
    add_input_limits(a)
    a.set_defaults(run=run)


def add_parser(sub) -> None:
    p = sub.add_parser("library", help="build, calibrate or describe a VFH handle library")
    lsub = p.add_subparsers(dest="library_command", required=True, metavar="ACTION")
    b = lsub.add_parser("build", help="build a library from a dataset's split")
    _dataset_options(b, "output .npz file", "train", "split to take the entries from (default train)")
    b.add_argument("--calibration-split", default=None, metavar="SPLIT",
                   help="then fit the score calibration on this split of the dataset (e.g. val; as "
                        "`doorkit library calibrate`; default: none, the recogniser's own score)")
    c = lsub.add_parser("calibrate", help="fit a library's score calibration on a held-out split "
                                          "(the score becomes the probability that the type is right)")
    c.add_argument("library", help="library .npz file")
    _dataset_options(c, "output .npz file (the library with its calibration)", "val",
                     "split to fit on, not the library's own (default val)")
    i = lsub.add_parser("info", help="entries per handle type and provenance")
    i.add_argument("library", help="library .npz file")
    i.set_defaults(run=run)
    p.set_defaults(run=run)


def run(args) -> int:
    from rich.console import Console
    from rich.table import Table

    from toolkit.recognition.library import VFHLibrary
    console = Console()
    if args.library_command in ("build", "calibrate"):
        from pathlib import Path

        from toolkit.io.output import check_output_file, output_lock
        with output_lock(args.out), limits_of(args):
            from toolkit.io.store import is_url
            inputs = [] if is_url(args.dataset) else [Path(args.dataset) / "manifest.parquet"]
            if args.library_command == "calibrate":
                inputs.append(args.library)
            check_output_file(args.out, "library", inputs, args.force)
            # Heavy imports once the output is ours: a refused command ends at once.
            from evaluation.library_build import build_library, calibrate_library
            from toolkit.recognition.pipeline import load_pipeline_config
            cfg = load_pipeline_config(args.config)
            if args.library_command == "build":
                which = args.split + (f" ({', '.join(args.sensor)})" if args.sensor else "")
                with progress_bar(f"library from {which}", unit="scans") as update:
                    lib = build_library(args.dataset, args.split, cfg, update, sensors=args.sensor,
                                        workers=args.workers, **executor_kwargs(args))
            else:
                lib = VFHLibrary.load(args.library)
            split = args.split if args.library_command == "calibrate" else args.calibration_split
            if split is not None:
                with progress_bar(f"score calibration on {split}", unit="scans") as update:
                    lib, _ = calibrate_library(lib, args.dataset, split, cfg, args.sensor, update,
                                               workers=args.workers, **executor_kwargs(args))
            path = lib.save(args.out)
        console.print(f"{path}: {len(lib)} entries ({lib.provenance.get('skipped', 0)} scans skipped), "
                      f"{path.stat().st_size / 1e6:.2f} MB")
        if lib.calibration is not None:
            f = lib.calibration.get("fitted_on", {})
            console.print(f"score calibration: fitted on {f.get('answered')} answered scans of split "
                          f"{f.get('split')!r} ({100 * lib.calibration['hit_rate']:.1f} % right)")
        return 0
    lib = VFHLibrary.load(args.library)
    # A title is wrapped to the table's width, which cuts a long path mid-name; a line is not.
    console.print(f"{args.library}: {len(lib)} entries", soft_wrap=True)
    table = Table()
    table.add_column("type")
    table.add_column("entries", justify="right")
    for t, n in lib.summary().items():
        table.add_row(t, str(n))
    console.print(table)
    prov = lib.provenance
    for k in ("dataset", "split", "sensors", "scans", "skipped", "built"):
        if k in prov and not (k == "sensors" and prov[k] is None):  # None: every sensor
            console.print(f"{k}: {prov[k]}")
    fitted = (lib.calibration or {}).get("fitted_on")
    console.print("score calibration: " + ("none (the recogniser's own score)" if lib.calibration is None else
                                           f"{fitted.get('split')!r} of {fitted.get('dataset')}, "
                                           f"{fitted.get('answered')} scans" if fitted else "yes"))
    return 0
