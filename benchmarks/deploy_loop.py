"""Timing of the 1 kHz deploy loop against the simulated leg, with the machine's own floor.

Usage: ``python benchmarks/deploy_loop.py [--seconds 60] [--write-docs]``

Two processes, as on the robot computer: ``vllsa sim-leg --clock lockstep`` in
a subprocess on one end of a socat pty pair (``--interface``: ``vllsa_serial``,
the buffered serial bus of :mod:`vllsa_gym.deploy.serial_bus`, or python-can's ``serial``),
the deploy runtime in this process on the other end with its real-time clock
(absolute 1 ms deadlines, sleep-then-spin, SCHED_FIFO and a CPU pin when
permitted), running the VS policy for ``--seconds`` (hopping again and again).
In the same run, half before and half after (while the sim-leg is not running), a bare loop on the same clock with
no work measures the machine's floor.  Printed as a Markdown table: lateness of
each tick (wake-up minus deadline: p50, p99, p99.9, max), deadlines missed,
controller and policy time per tick.  ``--write-docs`` puts the table and the
command into ``docs/performance.md`` under "Deploy loop" (other sections kept).

Goals: p99 lateness ≤ 100 µs on a quiet machine and ≤ 1.2× the bare loop's p99
on a noisy one; controller compute per tick under the paper's 30 µs (STM32F407).
Needs socat and pyserial.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from vllsa_gym.deploy.bus import SERIAL_INTERFACES, open_bus
from vllsa_gym.deploy.logs import FrameLog, TraceLog
from vllsa_gym.deploy.policies import load_policy
from vllsa_gym.deploy.runtime import DeployRuntime, RuntimeConfig
from vllsa_gym.deploy.safety import SafetyLimits
from vllsa_gym.deploy.timing import (
    DEFAULT_FIFO_PRIORITY,
    DEFAULT_SPIN_WINDOW_S,
    RealtimeClock,
    apply_realtime,
    bare_loop,
    restore_scheduler,
)

_PAPER_US = 30.0  # controller time per tick on the STM32F407 [µs] (Sec. IV-B)
_P99_GOAL_US = 100.0  # p99 lateness goal on a quiet machine [µs]
_NOISY_RATIO_GOAL = 1.2  # p99 lateness goal relative to the bare loop on a noisy machine [-]
_PTY_WAIT_S = 5.0  # longest wait for socat's links [s]
_LEG_START_S = 60.0  # longest start-up of the sim-leg and the loop [s]
_SECTION = "## Deploy loop"
_DOCS = Path(__file__).resolve().parents[1] / "docs" / "performance.md"
_MANY_HOPS = 1_000_000  # hop for the whole run
_TIMING_ONLY_LIMITS = SafetyLimits(max_consecutive_overruns=10**9, max_feedback_age_ticks=10**9)
"""The benchmark measures timing: overruns and late feedback are counted, not turned into a safe stop."""


def _start_pty_pair(folder: Path) -> tuple[subprocess.Popen, Path, Path]:
    if shutil.which("socat") is None:
        raise SystemExit("benchmark needs socat (apt-get install socat)")
    a, b = folder / "ptyA", folder / "ptyB"
    proc = subprocess.Popen(["socat", f"pty,raw,echo=0,link={a}", f"pty,raw,echo=0,link={b}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + _PTY_WAIT_S
    while not (a.exists() and b.exists()):
        if time.monotonic() > end:
            raise SystemExit("socat did not create the pty pair")
        time.sleep(0.02)
    return proc, a, b


def _wait_for_leg(bus, leg: subprocess.Popen) -> None:
    """Block until the sim-leg's first frame (its idle heartbeat) arrives, then drop what came.

    The robot's drivers are up before ``vllsa deploy`` starts; so is the sim-leg here, or its start-up
    (imports, MuJoCo) would share the cores with the loop's first ticks.
    """
    end = time.monotonic() + _LEG_START_S
    while bus.recv(timeout=0) is None:
        if leg.poll() is not None or time.monotonic() > end:
            raise SystemExit(f"the sim-leg sent nothing within {_LEG_START_S:g} s (exit code {leg.poll()})")
        time.sleep(0.01)
    while bus.recv(timeout=0) is not None:
        pass


def _row(name: str, s: dict, ticks_label: str = "") -> str:
    return (f"| {name} | {int(s['ticks'])}{ticks_label} | {s['lateness_p50']:.1f} | {s['lateness_p99']:.1f} | "
            f"{s['lateness_p99.9']:.1f} | {s['lateness_max']:.1f} | {int(s['missed'])} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="deploy loop run time [s] (default 60)")
    parser.add_argument("--bare-seconds", type=float, default=None,
                        help="bare loop run time [s], half before and half after (default: --seconds)")
    parser.add_argument("--spin-window-us", type=float, default=DEFAULT_SPIN_WINDOW_S * 1e6,
                        help="spin window before each deadline [µs]")
    parser.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO / a CPU pin")
    parser.add_argument("--interface", choices=sorted(SERIAL_INTERFACES), default="vllsa_serial",
                        help="python-can interface on both ends of the pty pair (default vllsa_serial, the "
                             "buffered one; serial: python-can's own)")
    parser.add_argument("--write-docs", action="store_true", help=f"write the result into {_DOCS}")
    args = parser.parse_args(argv)
    bare_s = args.seconds if args.bare_seconds is None else args.bare_seconds
    spin = args.spin_window_us * 1e-6
    command = "python benchmarks/deploy_loop.py " + " ".join(argv if argv is not None else sys.argv[1:])

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        report = None if args.no_realtime else apply_realtime(DEFAULT_FIFO_PRIORITY, -1)
        print("real-time: " + (report.describe() if report else "not requested"), flush=True)
        floor_before = bare_loop(bare_s / 2, RealtimeClock(spin_window_s=spin))
        socat, a, b = _start_pty_pair(folder)
        bus = open_bus(args.interface, str(a), receive_timeout=0.0)  # at once: socat drops a side nobody holds
        leg = subprocess.Popen([sys.executable, "-m", "vllsa_gym.cli", "sim-leg", "--interface", args.interface,
                                "--channel", str(b), "--clock", "lockstep"],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if report is not None and report.other_cpus:  # the leg's side off the loop's core, as on the robot
            for child in (socat, leg):
                os.sched_setaffinity(child.pid, report.other_cpus)
        try:
            _wait_for_leg(bus, leg)
            config = RuntimeConfig(n_hops=_MANY_HOPS, max_time=args.seconds, startup_timeout=_LEG_START_S,
                                   fault_hold_time=args.seconds, listen_time=0.0, limits=_TIMING_ONLY_LIMITS)
            runtime = DeployRuntime(bus, load_policy("vs"), RealtimeClock(spin_window_s=spin), config,
                                    FrameLog(folder / "frames.asc"), TraceLog(folder / "trace.csv"))
            print(f"deploy loop for {args.seconds:g} s against the sim-leg (lockstep, {args.interface} over socat) ...",
                  flush=True)
            result = runtime.run()
            bus.shutdown()
        finally:
            leg.terminate()
            leg_out = leg.communicate(timeout=30)[0]
            if leg.returncode not in (0, -15):
                print(f"sim-leg exited with {leg.returncode}:\n{leg_out}", file=sys.stderr)
            socat.terminate()
            socat.wait(timeout=10)
        floor_after = bare_loop(bare_s / 2, RealtimeClock(spin_window_s=spin))
        if report is not None and report.fifo:
            restore_scheduler()

    floor = floor_before
    floor.lateness.extend(floor_after.lateness)
    floor.compute.extend(floor_after.compute)
    floor.policy.extend(floor_after.policy)
    floor.work.extend(floor_after.work)
    fs, ds = floor.summary(), result.timing
    startup = result.enabled_tick or 0
    ratio = ds["lateness_p99"] / fs["lateness_p99"] if fs["lateness_p99"] > 0 else float("nan")
    load = os.getloadavg()
    lines = [
        f"Machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} (1/5/15 min) at the end; "
        f"{report.describe() if report else 'no real-time scheduling requested'}; "
        f"spin window {args.spin_window_us:g} µs.",
        "",
        "| loop | ticks | lateness p50 [µs] | p99 [µs] | p99.9 [µs] | max [µs] | deadlines missed |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
        _row("bare clock, no work (floor)", fs),
        _row("deploy: VS policy vs sim-leg", ds),
        "",
        "| per tick (deploy run) | p50 [µs] | p99 [µs] | max [µs] |",
        "| --- | ---: | ---: | ---: |",
        f"| controller (HopController.tick) | {ds['compute_p50']:.1f} | {ds['compute_p99']:.1f} | "
        f"{ds['compute_max']:.1f} |",
        f"| controller + policy (obs, act, checks, mapping) | {ds['control_p50']:.1f} | {ds['control_p99']:.1f} | "
        f"{ds['control_max']:.1f} |",
        f"| whole tick (drain, decode, safety, encode, send, log) | {ds['work_p50']:.1f} | {ds['work_p99']:.1f} | "
        f"{ds['work_max']:.1f} |",
        "",
        f"p99 lateness: deploy / bare = **{ratio:.2f}** (goal ≤ {_NOISY_RATIO_GOAL} on a noisy machine; "
        f"≤ {_P99_GOAL_US:g} µs absolute on a quiet one: {'met' if ds['lateness_p99'] <= _P99_GOAL_US else 'not met'}); "
        f"controller p99 {ds['compute_p99']:.1f} µs vs the paper's {_PAPER_US:g} µs "
        f"({'under' if ds['compute_p99'] < _PAPER_US else 'over'}). "
        f"Run outcome: {result.outcome.value} ({result.detail}); faults: "
        f"{', '.join(f'{f.reason.value} at tick {f.tick}' for f in result.faults) or 'none'}; "
        f"enabled at tick {startup}; frames sent {result.frames['sent']}, accepted {result.frames['accepted']}, "
        f"malformed {result.frames['malformed']}, counter gaps {result.frames['counter_gaps']}.",
    ]
    table = "\n".join(lines)
    print()
    print(table)
    print("\nsim-leg: " + leg_out.strip().replace("\n", "\n  "))
    if args.write_docs:
        _write_docs(table, command, args.interface)
        print(f"\nwrote the '{_SECTION}' section of {_DOCS}")
    return 0


def _write_docs(table: str, command: str, interface: str) -> None:
    body = (f"{_SECTION}\n\n`{command.strip()}` ({time.strftime('%Y-%m-%d')}). The deploy runtime "
            "(`vllsa_gym.deploy.runtime`, real-time clock: absolute 1 ms deadlines, sleep then spin) runs the VS "
            "policy against `vllsa sim-leg --clock lockstep` in a second process over a socat pty pair "
            f"(python-can interface `{interface}`); the bare loop is the same clock with no work, half before and "
            "half after. "
            "Lateness = wake-up time − deadline. A deadline is missed when a tick's command goes out after the "
            "next tick's deadline (or a whole period is skipped).\n\n" + table + "\n")
    text = _DOCS.read_text(encoding="utf-8") if _DOCS.exists() else "# Performance\n"
    start = text.find(_SECTION)
    if start < 0:
        text = text.rstrip("\n") + "\n\n" + body
    else:
        end = text.find("\n## ", start + len(_SECTION))
        text = text[:start] + body + (text[end + 1:] if end >= 0 else "")
    _DOCS.parent.mkdir(parents=True, exist_ok=True)
    _DOCS.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    raise SystemExit(main())
