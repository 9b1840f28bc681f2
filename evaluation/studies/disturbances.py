"""Opening trials against disturbances: each disturbance of toolkit.trials.disturb swept over
its levels on the same scenes, success against each level with Wilson and scene-bootstrap 95 %
intervals (study.md/html with a figure, study.json).

Each distinct setting runs once, into OUT/runs/<label>/ (trials.parquet and report of
toolkit.trials.batch.run_batch), so that the undisturbed run is shared by every sweep and a
study run again resumes where it stopped.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from toolkit.trials.batch import run_batch, wilson
from toolkit.trials.disturb import Disturbances

from ..plots import new_figure, to_png
from ..scene_bootstrap import rate_interval
from .common import _write_json, write_pages

# (sweep, level shown, settings). The undisturbed trial (the scene's own closer, if any) heads
# every sweep but the closer's, whose levels replace the scene's closer (0: none).
SWEEPS: dict[str, list[tuple[str, dict[str, Any]]]] = {
    "closer": [("none", {"closer": 0})] + [(f"EN {n}", {"closer": n}) for n in (1, 2, 3, 4)],
    "hinge_friction": [(f"x{f:g}", {"hinge_friction": f}) for f in (1.0, 5.0, 20.0)],
    "handle_spring": [(f"x{f:g}", {"handle_spring": f}) for f in (1.0, 2.0, 3.0)],
    "odometry": [(f"{100 * xy:g} cm, {math.degrees(yaw):g} deg", {"odometry_xy": xy, "odometry_yaw": yaw})
                 for xy, yaw in ((0.0, 0.0), (0.02, math.radians(1.0)), (0.05, math.radians(3.0)))],
}
AXIS = {"closer": "closer (EN 1154 power size)", "hinge_friction": "hinge friction (factor)",
        "handle_spring": "handle return spring (factor)", "odometry": "odometry error (std. dev., xy and yaw)"}
# EN 1154 power sizes 1 to this one: the closers the trials' success target below is set for
# (pooled over the closer sweep's levels 1..CLOSER_TARGET_SIZE, every trial with a closer).
CLOSER_TARGET_SIZE, CLOSER_TARGET = 3, 0.90


def level_rows(sweep: str, levels: list[tuple[str, Disturbances]], tables: dict[str, pd.DataFrame],
               rng: np.random.Generator) -> list[dict[str, Any]]:
    """One row per level: trials, successes, rate, Wilson and scene-bootstrap 95 % intervals,
    failure causes."""
    rows = []
    for shown, d in levels:
        df = tables.get(d.label)
        if df is None or not len(df):
            continue
        causes = df.cause.dropna().value_counts()
        rows.append({"sweep": sweep, "level": shown, "disturb": d.label, **success_rate(df, rng),
                     "causes": {str(c): int(v) for c, v in causes.items()}})
    return rows


def success_rate(df: pd.DataFrame, rng: np.random.Generator) -> dict[str, Any]:
    """n, success, rate (NaN for no trials), Wilson and scene-bootstrap 95 % intervals of the
    trials in df (columns scene_id, success)."""
    k, n = int(df.success.astype(bool).sum()), len(df)
    _, blo, bhi = rate_interval(df.success.to_numpy(bool), df.scene_id.to_numpy(), rng)
    return {"n": n, "success": k, "rate": k / n if n else float("nan"), "wilson95": list(wilson(k, n)),
            "bootstrap95": [blo, bhi]}


def figure(rows: list[dict[str, Any]]) -> bytes:
    """Success rate against level, one panel per sweep, Wilson 95 % bars."""
    sweeps = list(dict.fromkeys(r["sweep"] for r in rows))
    fig = new_figure(3.2 * max(len(sweeps), 1), 3.0)
    axes = fig.subplots(1, max(len(sweeps), 1), squeeze=False)[0]
    for ax, sweep in zip(axes, sweeps):
        rs = [r for r in rows if r["sweep"] == sweep]
        x = np.arange(len(rs))
        rate = np.array([r["rate"] for r in rs])
        lo = np.array([r["wilson95"][0] for r in rs])
        hi = np.array([r["wilson95"][1] for r in rs])
        ax.errorbar(x, 100 * rate, yerr=[100 * (rate - lo), 100 * (hi - rate)], fmt="o-", capsize=3)
        ax.set_xticks(x, [r["level"] for r in rs], rotation=30, fontsize=7)
        ax.set_ylim(0, 102)
        ax.set_xlabel(AXIS.get(sweep, sweep), fontsize=8)
        ax.set_ylabel("success (%)", fontsize=8)
        ax.grid(alpha=0.3)
        if sweep == "closer":
            ax.axhline(100 * CLOSER_TARGET, color="grey", ls=":", lw=1)
    return to_png(fig)


def _pct(v: float) -> str:
    return f"{100 * v:.1f}"


def disturbance_study(dataset: str | Path, out: str | Path, *, scenes: int = 12, workers: int = 1, seed: int = 0,
                      oracle: bool = False, hold: str = "contact", sweeps: tuple[str, ...] = tuple(SWEEPS),
                      progress: Callable[[str], None] | None = print) -> dict[str, Any]:
    """Run every level of `sweeps` (keys of SWEEPS) on the dataset's first `scenes` scenes (one
    mode: perception, or the oracle), then write study.json, study.md and study.html in out.
    Returns {"rows": [...], "closer_up_to_target": {...}, "paths": {...}}."""
    unknown = sorted(set(sweeps) - set(SWEEPS))
    if unknown:
        raise ValueError(f"unknown sweep(s) {unknown}: expected some of {list(SWEEPS)}")
    out = Path(out)
    levels = {s: [(shown, Disturbances(**kw)) for shown, kw in SWEEPS[s]] for s in sweeps}
    tables: dict[str, pd.DataFrame] = {}
    for s in sweeps:
        for shown, d in levels[s]:
            if d.label in tables:
                continue
            if progress:
                progress(f"{s} {shown}: {scenes} scenes ({d.label})")
            df = run_batch(dataset, scenes, out / "runs" / d.label.replace("=", "-").replace(",", "_"),
                           workers=workers, oracle=oracle, seed=seed, hold=hold, progress=None, disturbances=d)
            tables[d.label] = df[(df.oracle.astype(bool) == oracle) & (df.seed.astype(int) == seed)]
    rng = np.random.default_rng(0)
    rows = [r for s in sweeps for r in level_rows(s, levels[s], tables, rng)]
    result: dict[str, Any] = {"dataset": str(dataset), "scenes": scenes, "seed": seed, "hold": hold,
                              "mode": "oracle" if oracle else "perception", "rows": rows}
    if "closer" in sweeps:
        pooled = pd.concat([pd.DataFrame(columns=["scene_id", "success"])]
                           + [tables[d.label] for _, d in levels["closer"] if 1 <= (d.closer or 0) <= CLOSER_TARGET_SIZE])
        result["closer_up_to_target"] = {"sizes": f"1-{CLOSER_TARGET_SIZE}", **success_rate(pooled, rng),
                                         "target": CLOSER_TARGET}
    header = ["level", "settings", "success", "Wilson 95 %", "scene bootstrap 95 %", "failure causes"]
    tables_md = [(AXIS[s], header, [[r["level"], r["disturb"], f"{r['success']}/{r['n']} = {_pct(r['rate'])} %",
                                     f"[{_pct(r['wilson95'][0])}, {_pct(r['wilson95'][1])}]",
                                     f"[{_pct(r['bootstrap95'][0])}, {_pct(r['bootstrap95'][1])}]",
                                     ", ".join(f"{c} {v}" for c, v in r["causes"].items()) or "-"]
                                    for r in rows if r["sweep"] == s]) for s in sweeps]
    meta = (f"{result['mode']} trials, {hold} hold, the first {scenes} scenes of {dataset}, seed {seed}")
    if "closer_up_to_target" in result:
        c = result["closer_up_to_target"]
        meta += (f"; with closers of EN 1154 sizes 1-{CLOSER_TARGET_SIZE}: {c['success']}/{c['n']} = "
                 f"{_pct(c['rate'])} % [{_pct(c['wilson95'][0])}, {_pct(c['wilson95'][1])}] (target "
                 f"{_pct(CLOSER_TARGET)} %)")
    paths = write_pages(out, "study", "Opening trials against disturbances", tables_md, figure(rows),
                        "success against each disturbance's level (Wilson 95 % intervals)", meta)
    paths["json"] = _write_json(out / "study.json", result)
    result["paths"] = paths
    return result
