"""`doorkit bench list|make|run`: named, frozen benchmarks (evaluation.benchmark_version).

list  the benchmarks: config, seed, generator version, splits, scans and ground-truth hash.
make  generate a benchmark's dataset into --out and check its ground truth against the frozen hash.
run   score a recogniser (or --predictions) on a benchmark's dataset; the report names the benchmark,
      its version, the generator version and the method, and the data is checked first.
"""
from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="list, make and run frozen, versioned benchmarks",
                       description=__doc__.splitlines()[0])
    bsub = p.add_subparsers(dest="bench_command", required=True, metavar="ACTION")
    ls = bsub.add_parser("list", help="the benchmarks and their definitions")
    ls.set_defaults(run=run_list)
    mk = bsub.add_parser("make", help="generate a benchmark's dataset and check it")
    mk.add_argument("name")
    mk.add_argument("--out", required=True, type=Path, help="new dataset folder")
    mk.add_argument("--config", default=None, help="the benchmark's dataset config (default: its repository path)")
    mk.add_argument("--workers", type=int, default=1)
    mk.set_defaults(run=run_make)
    rn = bsub.add_parser("run", help="score a recogniser or a predictions file on a benchmark's dataset")
    rn.add_argument("name")
    rn.add_argument("dataset", help="the benchmark's dataset folder (doorkit bench make)")
    rn.add_argument("--out", required=True)
    rn.add_argument("--predictions", default=None, metavar="PRED.jsonl")
    rn.add_argument("--recognizer", default=None, metavar="SPEC")
    rn.add_argument("--method", default=None, help="the method's name in the report")
    rn.add_argument("--workers", type=int, default=1)
    rn.add_argument("--strict", action="store_true", help="problems in the predictions file are errors")
    rn.set_defaults(run=run_bench)


def run_list(args: argparse.Namespace) -> int:
    from evaluation.benchmark_version import BENCHMARKS
    for b in BENCHMARKS.values():
        print(f"{b.name}  v{b.version}  {b.config} (seed {b.seed}, config hash {b.config_hash})  generator "
              f"{b.generator_version}  splits {','.join(b.splits)}  {b.scans} scans  sha256 {b.sha256[:16]}...")
        if b.description:
            print(f"    {b.description}")
    return 0


def run_make(args: argparse.Namespace) -> int:
    from evaluation.benchmark_version import check_benchmark, get_benchmark
    from generators.config import load_config
    from generators.dataset.generate import generate_dataset
    from toolkit.errors import InputError
    from toolkit.io.output import check_output_dir, claim_dir

    from generators import __version__ as generator_version

    b = get_benchmark(args.name)
    if b.generator_version != generator_version:
        # Checked before hours of generating: this generator cannot make that benchmark's data.
        raise InputError(f"benchmark {b.name} is the data of generator {b.generator_version}, this generator is "
                         f"{generator_version}: its scenes would differ (use a benchmark of {generator_version})")
    cfg = load_config(args.config or b.config, **dict(b.overrides))
    if cfg.config_hash() != b.config_hash:
        raise InputError(f"{args.config or b.config}: config hash {cfg.config_hash()}, benchmark {b.name} needs "
                         f"{b.config_hash} (the config changed; use the benchmark's own)")
    check_output_dir(args.out, "dataset")
    generate_dataset(cfg, args.out, workers=max(1, args.workers))
    claim_dir(args.out, "dataset")
    info = check_benchmark(b.name, args.out)
    print(f"{args.out}: {b.name} v{b.version}, {info['scans']} scans in {', '.join(b.splits)}, "
          f"ground truth sha256 {info['sha256']} "
          f"({'matches the frozen one' if info['frozen'] else 'not frozen yet: this definition has no hash to check'})")
    return 0


def run_bench(args: argparse.Namespace) -> int:
    from . import evaluate as cli_evaluate
    ns = argparse.Namespace(source=args.dataset, out=args.out, library=None, config=None, split="test",
                            workers=args.workers, batch_size=64, strict=args.strict, rrd_worst=0, resume=False,
                            restart=False, worst_n=20, force=False, predictions=args.predictions,
                            recognizer=args.recognizer, method=args.method, benchmark=args.name)
    return cli_evaluate.run(ns)
