"""The ``vllsa sysid`` subcommand (imports only :mod:`argparse` at import time)."""

from __future__ import annotations

import argparse
import sys


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    """Register ``sysid`` on the ``vllsa`` subparsers."""
    p = subparsers.add_parser(
        "sysid", help="fit the plant's parameters to vllsa deploy logs (docs/sysid.md)",
        description="Replay the logged commands through the plant and fit the chosen parameters to the logged "
                    "angles, rates, currents and slider positions (least squares, 95 %% intervals).")
    p.add_argument("logs", nargs="+", metavar="LOG", help="vllsa deploy --log-dir folders (frames.asc/.blf + trace.csv)")
    p.add_argument("--out", required=True, metavar="FIT.json", help="the fit (plant_params= reads it)")
    p.add_argument("--params", default=None, metavar="NAME,...",
                   help="plant parameters to fit, comma-separated (default: both drives' k_t and R, both joints' "
                        "damping and frictionloss, the slider's F_c0, mu, breakaway_per_stiffness)")
    p.add_argument("--report", default=None, metavar="DIR", help="write report.md and one PNG per log here")
    p.add_argument("--rerun", default=None, metavar="FILE.rrd",
                   help="write a rerun recording of each log's signals beside the default and the fitted model's "
                        "(needs vllsa-gym[viz])")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sysid)


def _fail(message: str) -> int:
    print(f"vllsa sysid: error: {message}", file=sys.stderr)
    return 2


def _cmd_sysid(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from vllsa_gym.envs.plant_params import check_name
    from vllsa_gym.sysid.fit import DEFAULT_PARAMETERS, fit
    from vllsa_gym.sysid.predict import load_run
    from vllsa_gym.sysid.report import markdown, plot_run

    try:
        names = DEFAULT_PARAMETERS if args.params is None else \
            [check_name(n.strip()) for n in args.params.split(",") if n.strip()]
        if not names:
            raise ValueError(f"--params {args.params!r} names no parameter; valid: NAME,... of "
                             "vllsa_gym.envs.plant_params.PARAMETERS, or no --params for the default set")
        runs = [load_run(path) for path in args.logs]
    except ValueError as exc:
        return _fail(str(exc))
    result = fit(runs, names, progress=not args.no_progress)
    runs = result.runs(runs)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result.to_json(), indent=2) + "\n", encoding="utf-8")
    table = markdown(result)
    print(table, end="")
    if args.report is not None:
        folder = Path(args.report)
        folder.mkdir(parents=True, exist_ok=True)
        pngs = [plot_run(data, result, folder / f"log{k}.png") for k, data in enumerate(runs)]
        (folder / "report.md").write_text(table + "\n" + "\n".join(f"![{p.stem}]({p.name})" for p in pngs) + "\n",
                                          encoding="utf-8")
    if args.rerun is not None:
        from vllsa_gym.sysid.recording import write_recording

        print(f"recording written to {write_recording(runs, result, args.rerun)}")
    print(f"fit written to {out}")
    return 0
