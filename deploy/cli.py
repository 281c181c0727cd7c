"""The ``vllsa deploy`` and ``vllsa sim-leg`` subcommands.

This module imports only :mod:`argparse` at import time (``vllsa --help`` stays
fast and mujoco-free); each handler imports what it needs when it runs, and
only ``sim-leg`` imports the simulator.

Exit status of ``deploy``: 0 completed (or stopped by SIGINT/SIGTERM after the
safe command), 1 an exception (the safe command was sent first), 2 a bad
option, config or policy file, 3 a safety fault, 4 start-up checks failed.
"""

from __future__ import annotations

import argparse
import sys

DEPLOY_EPILOG = """\
examples:
  vllsa deploy --policy vs                                   # the robot: socketcan can0, real-time
  vllsa deploy --policy runs/ppo/policy.json --config can.ini
  socat pty,raw,echo=0,link=/tmp/canA pty,raw,echo=0,link=/tmp/canB &
  vllsa sim-leg --interface serial --channel /tmp/canB --clock lockstep &
  vllsa deploy --policy vs --interface serial --channel /tmp/canA --clock lockstep
"""


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    """Register ``deploy`` and ``sim-leg`` on the ``vllsa`` subparsers."""
    p = subparsers.add_parser(
        "deploy", help="run a policy on the leg over CAN at 1 kHz (or on the simulated leg)",
        description="Start-up checks, then the controller every tick and the policy at its decimation, "
                    "with the safety supervisor; every frame and a per-tick trace are logged.",
        epilog=DEPLOY_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", required=True,
                   help="built-in vs, chs, cls, or an exported MLP (NAME.npz + NAME.json)")
    _bus_arguments(p)
    p.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                   help="realtime: absolute 1 ms deadlines (the robot); lockstep: each tick waits for the "
                        "leg's answer (a simulated leg in lockstep) (default: %(default)s)")
    p.add_argument("--lockstep-timeout", type=float, default=0.05, metavar="S",
                   help="lockstep: longest wait for the leg's answer [s] (default: %(default)s)")
    p.add_argument("--spin-window-us", type=float, default=300.0, metavar="US",
                   help="realtime: spin instead of sleep this long before each deadline [µs] (default: %(default)s)")
    p.add_argument("--n-hops", type=int, default=1, help="hops after the jump command (default: %(default)s)")
    p.add_argument("--settle-time", type=float, default=0.3, metavar="S",
                   help="stance before the jump command [s] (default: %(default)s)")
    p.add_argument("--max-time", type=float, default=3.0, metavar="S",
                   help="longest run after enable [s] (default: %(default)s)")
    p.add_argument("--startup-timeout", type=float, default=1.0, metavar="S",
                   help="longest wait for every node and an accepted enable [s] (default: %(default)s)")
    p.add_argument("--session-id", type=int, default=None, help="controller session 1-255 (default: random)")
    p.add_argument("--log-dir", default=None, metavar="DIR",
                   help="folder for frames.asc/.blf and trace.csv (default: runs/deploy/<date-time>)")
    p.add_argument("--frame-format", choices=("asc", "blf"), default="asc",
                   help="CAN log format (default: %(default)s)")
    p.add_argument("--rerun", metavar="spawn|serve|FILE.rrd",
                   help="show the controller's trace live in rerun: a viewer, the web viewer, or a recording "
                        "(needs vllsa-gym[viz])")
    p.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO or a CPU pin")
    p.add_argument("--priority", type=int, default=45, help="SCHED_FIFO priority 1-99 (default: %(default)s)")
    p.add_argument("--cpu", type=int, default=-1, help="CPU to pin to; -1: the last allowed (default: %(default)s)")
    p.set_defaults(func=_cmd_deploy)

    p = subparsers.add_parser(
        "sim-leg", help="the simulated in-place leg as a CAN node (feedback, heartbeats, commands, faults)",
        description="LegPlant (mount inplace) playing the hip, knee and slider drivers with the leg's DBC.")
    _bus_arguments(p)
    p.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                   help="realtime: the plant steps at 1 kHz of wall time; lockstep: one plant tick per "
                        "received command (default: %(default)s)")
    p.add_argument("--fault", action="append", default=[], metavar="KIND@TICK[:TICKS]",
                   help="inject a fault at a plant tick: drop, delay, replay, corrupt, silence (repeatable), "
                        "e.g. drop@500:10, silence@800, delay@300:6")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after this wall time [s] (default: until SIGINT/SIGTERM)")
    p.add_argument("--pose", choices=("stance", "home"), default="stance",
                   help="initial pose: the controller's stance with the foot down, or the model's keyframe")
    p.add_argument("--plant-params", default=None, metavar="FIT.json",
                   help="the plant's constants from a fit (vllsa sysid --out) or hidden test values "
                        "(docs/sysid.md) (default: the model's)")
    p.set_defaults(func=_cmd_sim_leg)


def _bus_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--protocol", choices=("vllsa", "lktech"), default="vllsa",
                   help="joint motors' protocol: vllsa (the leg's DBC) or lktech (LK-TECH MG8016 motor protocol, "
                        "slider on the DBC through a bridge node; docs/protocol.md) (default: %(default)s)")
    p.add_argument("--interface", default=None,
                   help="python-can interface (default: socketcan, or the config file's)")
    p.add_argument("--channel", default=None, help="python-can channel (default: can0, or the config file's)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="python-can config file (INI, [default] section with interface, channel, bitrate)")


def _fail(command: str, message: str, status: int = 2) -> int:
    print(f"vllsa {command}: error: {message}", file=sys.stderr)
    return status


def _cmd_deploy(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from vllsa_gym.deploy.bus import BusConfigError, bus_kwargs, check_channel, open_bus
    from vllsa_gym.deploy.logs import FRAME_LOG_STEM, TRACE_FILE, FrameLog, TraceLog, prepare_log_dir
    from vllsa_gym.deploy.lktech import make_protocol
    from vllsa_gym.deploy.policies import PolicyFileError, load_policy
    from vllsa_gym.deploy.runtime import EXIT_ERROR, SEND_TIMEOUT_S, DeployRuntime, RuntimeConfig
    from vllsa_gym.deploy.timing import LockstepClock, RealtimeClock, apply_realtime, restore_scheduler

    problem = _rerun_target_problem(args.rerun)
    if problem:
        return _fail("deploy", problem)
    try:
        policy = load_policy(args.policy)
        protocol = make_protocol(args.protocol)
        config = RuntimeConfig(n_hops=args.n_hops, settle_time=args.settle_time, max_time=args.max_time,
                               startup_timeout=args.startup_timeout, session_id=args.session_id)
        if args.clock == "realtime":
            clock = RealtimeClock(spin_window_s=args.spin_window_us * 1e-6)
        else:
            clock = LockstepClock(timeout_s=args.lockstep_timeout)
        check_channel(bus_kwargs(args.interface, args.channel, args.config, receive_timeout=0.0))  # before anything opens
        log_dir = prepare_log_dir(args.log_dir if args.log_dir
                                  else Path("runs", "deploy", time.strftime("%Y%m%d-%H%M%S")))
        frame_log = FrameLog(log_dir / f"{FRAME_LOG_STEM}.{args.frame_format}")
        trace = TraceLog(log_dir / TRACE_FILE)
    except (PolicyFileError, BusConfigError, ValueError, OSError) as exc:
        return _fail("deploy", str(exc))
    try:
        bus = open_bus(args.interface, args.channel, args.config, receive_timeout=0.0, send_timeout=SEND_TIMEOUT_S)
    except BusConfigError as exc:
        frame_log.close()
        trace.close()
        return _fail("deploy", str(exc))
    runtime = DeployRuntime(bus, policy, clock, config, frame_log, trace, protocol=protocol)
    # the viewer and the feed thread start before the loop's thread takes its priority and core
    feed = _start_rerun_feed(args.rerun, trace.path) if args.rerun else None
    report = None if args.no_realtime else apply_realtime(args.priority, args.cpu)
    print(f"policy {policy.name} ({policy.source}, {policy.mode}, decimation {policy.decimation}); "
          f"bus {bus.channel_info}; protocol {args.protocol}; clock {args.clock}; session {runtime.session_id}")
    print("real-time: " + (report.describe() if report is not None else "not requested (--no-realtime)"))
    print(f"logs: {frame_log.path}, {trace.path}", flush=True)
    try:
        result = runtime.run()
    except Exception as exc:  # noqa: BLE001 - reported; the runtime already sent the safe command
        print(f"vllsa deploy: error in the loop (safe command sent): {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_ERROR
    finally:
        bus.shutdown()
        if report is not None and report.fifo:
            restore_scheduler()
        if feed is not None:
            feed.stop()
    print(f"outcome: {result.outcome.value}: {result.detail}")
    print(f"phases: {' > '.join(result.phases) or '-'}")
    for fault in result.faults:
        print(f"fault at tick {fault.tick}: {fault.reason.value}: {fault.cause}: {fault.detail}")
    frames = result.frames
    print(f"frames: sent {frames['sent']}, accepted {frames['accepted']}, malformed {frames['malformed']} "
          f"({', '.join(f'{k} {v}' for k, v in frames.items() if k in _MALFORMED_KEYS and v)}), "
          f"counter gaps {frames['counter_gaps']}, bus errors {frames['bus_errors']}, "
          f"send failures {frames['send_failures']}, feedback refused {frames['refused_feedback']}, "
          f"drained before the first command {frames['drained_at_start']}")
    print(runtime.stats.report(runtime.clock.skipped, realtime=runtime.clock.realtime))
    return result.exit_code


_MALFORMED_KEYS = ("unknown_id", "bad_length", "out_of_range", "bad_counter", "not_data_frame", "decode_error")


def _cmd_sim_leg(args: argparse.Namespace) -> int:
    import signal

    from vllsa_gym.deploy.bus import BusConfigError, open_bus

    try:
        from vllsa_gym.deploy.sim_leg import LOCKSTEP_RECV_TIMEOUT_S, FaultSpec, SimLeg, SimLegError
    except ImportError as exc:
        return _fail("sim-leg", f"the simulated leg needs the simulator ({exc}); install vllsa-gym[sim]")
    try:
        faults = [FaultSpec.parse(text) for text in args.fault]
        timeout = LOCKSTEP_RECV_TIMEOUT_S if args.clock == "lockstep" else 0.0
        bus = open_bus(args.interface, args.channel, args.config, receive_timeout=timeout)
    except (SimLegError, BusConfigError, ValueError) as exc:
        return _fail("sim-leg", str(exc))
    stop = {"signal": None}

    def handler(signum, _frame):
        stop["signal"] = signum

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            leg = SimLeg(bus, clock=args.clock, faults=faults, pose=args.pose, motors=args.protocol,
                         plant_params=args.plant_params)
        except ValueError as exc:
            return _fail("sim-leg", str(exc))
        print(f"sim-leg on {bus.channel_info}; protocol {args.protocol}; clock {args.clock}; faults "
              f"{', '.join(args.fault) or 'none'}", flush=True)
        stats = leg.run(args.duration, stop=lambda: stop["signal"] is not None)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        bus.shutdown()
    print(f"plant ticks {stats.ticks}; commands {stats.commands} (enabled {stats.enabled_commands}, "
          f"foreign {stats.foreign_commands}); e-stops {stats.estops}; malformed {stats.malformed}; "
          f"frames sent {stats.frames_sent}, suppressed by faults {stats.frames_suppressed}")
    if stats.max_foot_height > float("-inf"):
        print(f"foot lift {stats.max_foot_height * 1e3:.1f} mm; hip rise {stats.jump_height * 1e3:.1f} mm")
    return 0


def _start_rerun_feed(target: str, trace_path):
    """The live rerun feed of ``--rerun`` (spawn, serve, or an .rrd path)."""
    from vllsa_gym.deploy.rerun_feed import TraceFeed

    if target == "spawn":
        return TraceFeed(trace_path, spawn=True).start()
    if target == "serve":
        return TraceFeed(trace_path, serve=True).start()
    return TraceFeed(trace_path, save=target).start()


def _rerun_target_problem(target: str | None) -> str | None:
    """Why a ``--rerun`` value is not valid, or None."""
    if target is None or target in ("spawn", "serve") or target.endswith(".rrd"):
        return None
    return f"--rerun {target!r} is not valid; valid: spawn, serve or a FILE.rrd path"
