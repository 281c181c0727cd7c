"""The committed monopod grid: a small summary of a grid run, and sample tasks that re-solve its points.

A grid run's JSON lines (:class:`~vllsa_gym.baselines.trajopt_grid.ResultStore`)
hold every solve with its decision vector and IPOPT multipliers: about 60 kB a
line at N = 30, far too much to commit.  :func:`export_grid` writes two files
from it:

* the **summary**: one JSON line per grid point (its best solve), per family-𝒞
  speed and per warm start of g_0, without vectors; a ResultStore reads it
  back, so the report and the plots are regenerated from it alone;
* the **samples**: for ``samples`` points drawn at random, the task that gave
  their committed optimum (the start gait's full record: decision vector and
  multipliers), so that re-solving them checks that the committed grid is what
  the code computes (``tests/test_trajopt.py``).
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from vllsa_gym.baselines.trajopt import TrajoptConfig, TrajoptResult
from vllsa_gym.baselines.trajopt_grid import (
    KIND_POINT,
    KIND_SEED,
    ResultStore,
    Task,
    point_key,
)

SAMPLES = 6
"""Points whose start task is committed with the summary."""
DATA_DIR = Path("docs/data")
SUMMARY = "monopod_grid.jsonl"
SAMPLES_FILE = "monopod_grid_samples.jsonl"
META = "monopod_grid_meta.json"


def export_grid(run_path, config: TrajoptConfig, summary_path, samples_path, samples: int = SAMPLES,
                seed: int = 0) -> dict:
    """Write the summary and the sample tasks of the grid run in ``run_path``; returns counts.

    Every line of the run is read once: the best success per (kind, point) and
    every warm start of g_0 go to the summary (with the ``source`` [k, v, CoT]
    of its start gait); the sampled points' start gaits are looked up by that
    source among all lines (a start gait may since have been improved).
    """
    best, seeds, lines = {}, [], []
    for text in Path(run_path).read_text().splitlines():
        if not text.strip():
            continue
        record = json.loads(text)
        if record.get("N") != config.N or record.get("foot_clearance") != config.foot_clearance:
            continue
        lines.append(record)
        kind = record["kind"]
        if kind == KIND_SEED:
            seeds.append(record)
            continue
        key = (kind, *point_key(record["k_l"], record["v_avg"]))
        if record["success"] and (key not in best or record["cot"] < best[key]["cot"]):
            best[key] = record
    summary = [_strip(r) for r in seeds] + [_strip(best[key]) for key in sorted(best)]
    Path(summary_path).parent.mkdir(parents=True, exist_ok=True)
    Path(summary_path).write_text("".join(json.dumps(r) + "\n" for r in summary))
    points = sorted(key for key in best if key[0] == KIND_POINT and best[key]["source"] is not None)
    rng = np.random.default_rng(seed)
    chosen = [points[i] for i in sorted(rng.choice(len(points), size=min(samples, len(points)), replace=False))]
    out = []
    for key in chosen:
        target = best[key]
        source = _find_source(lines, target["source"])
        out.append({"target": _strip(target), "start": source})
    Path(samples_path).write_text("".join(json.dumps(r) + "\n" for r in out))
    return {"lines": len(lines), "summary": len(summary), "samples": len(out)}


def _strip(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in ("a", "lam_x", "lam_g")}


def _find_source(lines: list, source: list) -> dict:
    """The full record whose (k_l, v_avg, CoT rounded to 9 digits) is ``source``."""
    k, v, cot = source
    for record in lines:
        if (record["success"] and point_key(record["k_l"], record["v_avg"]) == point_key(k, v)
                and record.get("cot") is not None and round(record["cot"], 9) == cot and "a" in record):
            return record
    raise ValueError(f"no line of the run holds the start gait {source}; valid: the run file of the summary")


def load_summary(summary_path, config: TrajoptConfig) -> ResultStore:
    """A ResultStore of the committed summary (results without vectors)."""
    return ResultStore(summary_path, config)


def grid_config(meta: dict) -> TrajoptConfig:
    """The TrajoptConfig (N, foot clearance) of the committed grid's ``meta``."""
    return TrajoptConfig(N=meta["N"], foot_clearance=meta["foot_clearance"])


def grid_spec(meta: dict):
    """The :class:`~vllsa_gym.baselines.trajopt_grid.GridSpec` of ``meta``'s ``k_grid`` and ``v_grid``."""
    from vllsa_gym.baselines import trajopt_grid as G

    return G.GridSpec.from_ranges(tuple(meta["k_grid"][:2]), meta["k_grid"][2], tuple(meta["v_grid"][:2]),
                                  meta["v_grid"][2])


def committed_families(data_dir=DATA_DIR):
    """𝒜 and 𝒞 (:class:`~vllsa_gym.baselines.trajopt_grid.Families`) of the committed grid in ``data_dir``."""
    from vllsa_gym.baselines import trajopt_grid as G

    meta = json.loads((Path(data_dir) / META).read_text())
    return G.families_from_store(grid_spec(meta), load_summary(Path(data_dir) / SUMMARY, grid_config(meta)))


def sample_tasks(samples_path, compiled: str = "never") -> list:
    """[(Task, committed CoT)] of the committed samples, to re-solve with :func:`run_task`.

    The task's config is the grid's (N, foot clearance, k_l fixed) with the
    ``compiled`` backend (the virtual machine by default: no compile needed).
    """
    out = []
    for text in Path(samples_path).read_text().splitlines():
        record = json.loads(text)
        target, start = record["target"], TrajoptResult.from_record(record["start"])
        config = TrajoptConfig(N=target["N"], foot_clearance=target["foot_clearance"], compiled=compiled)
        source = tuple(target["source"])
        multipliers = None if start.multipliers is None else tuple(tuple(m.tolist()) for m in start.multipliers)
        task = Task(target["kind"], target["k_l"], target["v_avg"], tuple(start.a.tolist()), start.N, source,
                    replace(config, free_k=False), multipliers)
        out.append((task, target["cot"]))
    return out



def write_report(summary_path, meta: dict, doc_path, img_dir, notes) -> str:
    """Regenerate the reproduction report and Fig. 3-5 from the committed summary alone.

    ``meta``: ``k_grid`` and ``v_grid`` ([lo, hi, step]), ``N``,
    ``foot_clearance``, ``seeds`` (warm starts of g_0), ``command`` (of the
    run) and ``timings`` ({label: s}); ``notes``: the bullets that explain the
    differences to the paper.
    """
    from vllsa_gym.baselines import trajopt_grid as G

    config, spec = grid_config(meta), grid_spec(meta)
    store = load_summary(summary_path, config)
    solved = {p: r for p, r in store.solved_points().items() if p in set(spec.points)}
    families = G.families_from_store(spec, store)
    seeds = [r for key, r in store.best.items() if key[0] == KIND_SEED]
    g0 = min(seeds, key=lambda r: r.cot)
    problem = "foot clearance" if config.foot_clearance else "paper's problem"
    plots = G.write_plots(spec, solved, families, Path(img_dir))
    text = G.reproduction_report({f"N = {g0.N}, {problem}": (g0, meta["seeds"])}, spec, config, families, solved,
                                 meta["command"], meta["timings"], notes)
    doc = Path(doc_path)
    text += "\n## Figures\n\n" + "".join(f"![{Path(p).stem}]({os.path.relpath(p, doc.parent)})\n\n" for p in plots)
    doc.write_text(text)
    return text


REPORT = Path("docs/reproduction_monopod.md")
IMG_DIR = Path("docs/img/monopod")


def main(argv=None) -> int:
    """``python -m vllsa_gym.baselines.trajopt_data export RUN ...`` or ``... report`` (from the repository root)."""
    import argparse
    import sys

    parser = argparse.ArgumentParser(prog="python -m vllsa_gym.baselines.trajopt_data", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="action", required=True)
    p = sub.add_parser("export", help="write docs/data from a grid run's JSON lines, then the report")
    p.add_argument("run", help="the run's grid.jsonl")
    p.add_argument("--k-grid", type=float, nargs=3, required=True, metavar=("LO", "HI", "STEP"))
    p.add_argument("--v-grid", type=float, nargs=3, required=True, metavar=("LO", "HI", "STEP"))
    p.add_argument("--N", type=int, required=True)
    p.add_argument("--paper-problem", action="store_true", help="the run used --paper-problem")
    p.add_argument("--seeds", type=int, required=True, help="warm starts of g_0 the run was given")
    p.add_argument("--command", required=True, help="the command of the run")
    p.add_argument("--timing", nargs=2, action="append", default=[], metavar=("LABEL", "SECONDS"))
    sub.add_parser("report", help="regenerate the report and Fig. 3-5 from docs/data")
    args = parser.parse_args(argv)
    if args.action == "export":
        config = TrajoptConfig(N=args.N, foot_clearance=not args.paper_problem)
        counts = export_grid(args.run, config, DATA_DIR / SUMMARY, DATA_DIR / SAMPLES_FILE)
        from vllsa_gym.baselines import trajopt_grid as G

        spec = G.GridSpec.from_ranges(tuple(args.k_grid[:2]), args.k_grid[2], tuple(args.v_grid[:2]), args.v_grid[2])
        store = load_summary(DATA_DIR / SUMMARY, config)
        meta = {"k_grid": args.k_grid, "v_grid": args.v_grid, "N": args.N, "foot_clearance": config.foot_clearance,
                "seeds": args.seeds, "command": args.command, "points": len(spec.points),
                "solved": len(set(store.solved_points()) & set(spec.points)), "run_lines": counts["lines"],
                "timings": {label: float(seconds) for label, seconds in args.timing}}
        (DATA_DIR / META).write_text(json.dumps(meta, indent=1) + "\n")
        print(f"wrote {DATA_DIR}: {counts}")
    meta = json.loads((DATA_DIR / META).read_text())
    write_report(DATA_DIR / SUMMARY, meta, REPORT, IMG_DIR, NOTES)
    print(f"wrote {REPORT} and {IMG_DIR}")
    sys.stdout.flush()
    return 0


NOTES = (
    "**Resolution.** Ours: Δk = 0.1 over [1, 13] as in the paper, Δv = 0.05 over [0.15, 1.4] (the paper: 0.01 "
    "over [0.14, 1.4]), N = 30 as in the paper. 𝒜 is therefore a minimum over the paper's 121 stiffness values; "
    "the coarser speed step only samples the curves less densely. On the Δk = 2 grid of the earlier report 𝒞 "
    "came out cheaper than 𝒜 at one speed; at Δk = 0.1 the gap is ≥ 0 everywhere, as it must be.",
    "**The shape agrees.** k_l*(v) falls with speed (stiff legs for slow gaits, compliant ones for fast gaits, "
    "Sec. IV), the largest gap is at the slow end (ours at v_avg = 0.15-0.3, the paper's at ≈ 0.3), and the two "
    "curves nearly meet in the middle (ours 0.5-0.7, the paper's 0.6-0.8).",
    "**Our bounds b make the fast half cheaper for 𝒞 than the paper's.** The bounds of eq. 16 are not published; "
    "ours (`TrajoptBounds`) hold the leg length at l ≥ 0.5 l_o. That bound is active in the stance of every 𝒜 gait "
    "at v_avg ≥ 0.95 and of every 𝒞 gait at v_avg ≥ 1.2, and of no 𝒜 gait below 0.95 (checked on the solution "
    "vectors of the run): "
    "it stops k_l*(v) from falling further, so k_l* turns back up at high speed (3.9 at 1.0 → 4.6 at 1.4) and stays "
    "close to k_𝒞. Re-solving from the committed gaits with l ≥ 0.2 l_o (the same NLP, other lbx) moves k_l* to "
    "≈ 3.5 at 1.0 and 1.2 and ≈ 3.0 at 1.4 and lowers CoT 𝒜 there by 1 %, 7 % and 16 %, while the grid point "
    "k_l = 5.2 next to k_𝒞 drops by 0 %, 1 % and 8 %: the gap at 1.0, 1.2 and 1.4 grows from about 6 %, 3.5 % and "
    "1 % to about 7 %, 10 % and 11 % (local solves from the bounded gaits, so if anything less than the whole "
    "effect). A "
    "looser bound thus raises our mean gap toward the paper's 6-6.8 %; it also moves g_0's k_l* from 3.95 (where "
    "the bound is active) to ≈ 3.5, further from the paper's 4.44, so the paper's own bound is not simply looser.",
    "**The slow end.** No bound is active there, so the gap at v_avg ≈ 0.3 (ours about 9 %, the paper's 20 %) is "
    "the CoT rise along our slice from k_l* ≈ 7.4 to k_𝒞 ≈ 5.2. Our slices are flat near their minimum (Fig. 5), "
    "as the paper says of its own (Sec. IV); a 20 % rise needs a steeper slice or a k_l* further from k_𝒞, and "
    "the text does not give the paper's k_l*(v) or k_𝒞 to tell which.",
    "**g_0 and local minima.** All 8 warm starts of g_0 (the paper: 50) reach the same optimum, k_l* = 3.95 "
    "(paper 4.44) with t^S, t^F within 3 % of Fig. 2, so more starts would not change the seed. Every point was "
    "re-checked from each better-cost neighbour (up to twice per point and run, the paper's rule of Sec. III-C); "
    "at v_avg ≈ 0.35-0.55 the slices show a second, shallower minimum or a shoulder near k_l ≈ 2-2.5 beside "
    "the main one (Fig. 5), the paper's two consecutive parabolas.",
    "**The paper's own numbers** differ between its abstract (6.8 %) and Sec. IV (6 %).",
)
"""The bullets that explain the committed grid's differences to the paper (from reading the run's data)."""


if __name__ == "__main__":
    raise SystemExit(main())
