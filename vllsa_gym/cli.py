"""The ``vllsa`` command.

Each subcommand lives in its own function and imports what it needs when it
runs, so ``vllsa --help`` stays fast and ``vllsa deploy`` works on a robot
computer without mujoco or torch.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vllsa_gym.extras import missing_extra_message


def _cmd_actuator(args: argparse.Namespace) -> int:
    from vllsa_gym.actuator_report import build_rows, markdown_table, rows_as_json, write_plots

    rows = build_rows()
    print(markdown_table(rows))
    if args.json:
        _write_json(args.json, rows_as_json(rows))
    if not args.no_plots:
        for path in write_plots(Path(args.out)):
            print(f"wrote {path}")
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from vllsa_gym.calibration import SLIDER_FIT_FIELDS, fit_lever_arms, fit_slider
    from vllsa_gym.params import SliderParams, VLLSAParams

    levers = fit_lever_arms()
    print("## Lever arms e, a (eq. 2) from the stiffness measured at q = 12°\n")
    print("| parameter | fitted | stored default |\n| --- | ---: | ---: |")
    print(f"| e [mm] | {levers.e * 1e3:.4f} | {VLLSAParams().e * 1e3:.4f} |")
    print(f"| a [mm] | {levers.a * 1e3:.4f} | {VLLSAParams().a * 1e3:.4f} |")
    print("\nrelative residuals: " + ", ".join(f"{r:+.2e}" for r in levers.residuals))
    print("\n| inferred slider position | x [mm] |\n| --- | ---: |")
    for name, x in levers.hopping_positions.items():
        print(f"| {name} | {x * 1e3:.2f} |")
    print(f"| Table II K_max = 1787 N·m/rad | {levers.x_at_range_max * 1e3:.2f} |")
    result = {"e": levers.e, "a": levers.a, "lever_residuals": list(levers.residuals),
              "hopping_positions": levers.hopping_positions, "x_at_range_max": levers.x_at_range_max}
    if not args.skip_slider:
        spring = replace(VLLSAParams(), e=levers.e, a=levers.a)
        print("\n## Slider drive (Fig. 4c-d, Table II); fitting from the hand-made initial guess ...", flush=True)
        fit = fit_slider(spring)
        print("\n| parameter | fitted | stored default |\n| --- | ---: | ---: |")
        for name in SLIDER_FIT_FIELDS:
            print(f"| {name} | {getattr(fit.params, name):.6g} | {getattr(SliderParams(), name):.6g} |")
        print("\n| target | error % |\n| --- | ---: |")
        for name, rel in fit.residuals.items():
            print(f"| {name} | {100 * rel:+.1f} |")
        result["slider"] = {name: float(getattr(fit.params, name)) for name in SLIDER_FIT_FIELDS}
        result["slider_residuals"] = fit.residuals
    if args.json:
        _write_json(args.json, result)
    return 0


def _write_json(path: str, payload) -> None:
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(payload, indent=2, default=float) + "\n")
    print(f"wrote {target}")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``vllsa`` with every subcommand."""
    parser = argparse.ArgumentParser(prog="vllsa", description="VLLSA-leg: model, benchmark, train, deploy.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("actuator", help="the actuator model against every number the paper reports (Fig. 4)")
    p.add_argument("--json", metavar="PATH", help="also write the table as JSON")
    p.add_argument("--out", default="out/actuator", help="folder for the Fig. 4a-d PNG plots (default: %(default)s)")
    p.add_argument("--no-plots", action="store_true", help="print the table only")
    p.set_defaults(func=_cmd_actuator)

    p = sub.add_parser("calibrate", help="re-identify e, a and the slider drive from the paper's data")
    p.add_argument("--json", metavar="PATH", help="also write the fitted values as JSON")
    p.add_argument("--skip-slider", action="store_true", help="fit only the lever arms (instant)")
    p.set_defaults(func=_cmd_calibrate)

    # each package registers its own subcommands; their handlers import the heavy parts lazily
    from vllsa_gym.agents.cli import add_parsers as add_agent_parsers
    from vllsa_gym.bench.cli import add_parsers as add_bench_parsers
    from vllsa_gym.baselines.optimal_cli import add_parser as add_optimal_parser
    from vllsa_gym.viz.cli import add_parsers as add_view_parsers
    from vllsa_gym.deploy.cli import add_parsers as add_deploy_parsers
    from vllsa_gym.sysid.cli import add_parsers as add_sysid_parsers

    for add in (add_bench_parsers, add_optimal_parser, add_view_parsers, add_agent_parsers, add_deploy_parsers,
                add_sysid_parsers):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``vllsa`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ModuleNotFoundError as err:  # an extra the command needs is not installed: say which one
        hint = missing_extra_message(err)
        if hint is None:
            raise
        raise SystemExit(f"vllsa {args.command}: {hint}") from None


if __name__ == "__main__":
    sys.exit(main())
