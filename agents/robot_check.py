"""The robot path of an exported agent: its hop in the env against its hop over CAN on the simulated leg.

:func:`check_robot_path` loads an exported policy (``policy.json`` as
``vllsa export`` writes it) with the deploy side's own loader
(:func:`vllsa_gym.deploy.policies.load_policy`) and runs one hop twice:

* in the env (``InPlaceHop-v0`` at the policy's decimation and action mapping,
  no reset noise, seed 0): the phase changes from ``info["events"]`` and the
  foot lift of the hop;
* on the robot path: :class:`~vllsa_gym.deploy.runtime.DeployRuntime` on a
  python-can ``virtual`` bus in lockstep with
  :class:`~vllsa_gym.deploy.sim_leg.SimLeg` (a
  :class:`~vllsa_gym.deploy.timing.SteppedClock` steps the leg once per
  controller tick, one thread, deterministic): the phase changes from the
  runtime's trace and the highest foot point the leg saw.

It passes when the run completes without a fault, the phases come in the same
order, each change within :data:`TICK_TOLERANCE` ticks of the env's (ticks
counted from the jump command) and the lifts agree to :data:`LIFT_RTOL`.

Only the in-place leg has a robot path: the deploy side has no boom (its
runtime and sim-leg are the fixed-hip leg), so a policy trained on the boom
(gain set ``boom``) gets ``supported: False`` and the reason, not a verdict.
"""

from __future__ import annotations

import importlib.util
import math
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

IN_PLACE_ENV = "vllsa_gym/InPlaceHop-v0"
"""The env whose hop the robot path is compared with."""
ROBOT_PATH_GAINS = ("in_place",)
"""Gain sets the deploy side runs (the sim-leg is the in-place leg; there is no boom on the robot side)."""
TICK_TOLERANCE = 1
"""Largest difference of the tick of a phase change, bus against env [ticks of 1 ms]."""
LIFT_RTOL = 0.01
"""Largest relative difference of the foot lift, bus against env [-]."""
SESSION = 7
"""Controller session id of the check's runs."""
ANGLE_MARGIN_DEG = 5.0
"""Knee-angle margin of the check's safety limits [deg]: cHS-like schedules retract at high stiffness into
the knee stop and overshoot θ_K,max by up to 2.5°, which the default 2° would stop (a safety matter, not the
loop's)."""
ENABLE_ANSWERS = 2
"""Answers per node before enable: the leg sits unpowered until torque is enabled, and the default 10 answers
let it sag for 10 ticks, which alone moves a VS landing by 2 ticks and its lift by 1 % (the env settles
straight from its reset pose); the handshake has its own tests, this check compares the loop."""


@dataclass
class RobotPathResult:
    """The verdict of :func:`check_robot_path` (``asdict`` of it is the card's ``robot_path`` entry)."""

    policy: str
    supported: bool
    passed: bool | None
    """None where not supported."""
    reason: str
    """What failed, or why the check does not apply ("" when it passed)."""
    env_changes: list = field(default_factory=list)
    """(ticks after the jump, phase) of every phase change in the env."""
    bus_changes: list = field(default_factory=list)
    """The same on the robot path."""
    env_lift: float = math.nan
    bus_lift: float = math.nan
    """Foot lift [m] in the env and on the sim-leg."""
    max_tick_error: int | None = None
    lift_rel_error: float = math.nan
    outcome: str = ""
    """The runtime's outcome (``COMPLETED`` for a normal end)."""

    def to_card(self) -> dict:
        """A JSON-ready dict (lists of [tick, phase])."""
        d = asdict(self)
        d["env_changes"] = [list(c) for c in self.env_changes]
        d["bus_changes"] = [list(c) for c in self.bus_changes]
        return d


def env_hop(loaded, env_kwargs: dict | None = None) -> tuple[list[tuple[int, str]], float]:
    """The env's hop under ``loaded`` (its decimation and action mapping): (ticks after the jump, phase) of
    each phase change, and the foot lift of the hop [m]."""
    import gymnasium as gym

    import vllsa_gym.envs  # noqa: F401 - registers the ids

    env = gym.make(IN_PLACE_ENV, decimation=loaded.decimation, action_mode=loaded.mode, n_levels=loaded.n_levels,
                   vmc_residual=loaded.vmc_residual, reset_noise_scale=0.0, **(env_kwargs or {})).unwrapped
    loaded.policy.reset()
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(loaded.policy.act(obs))
        done = terminated or truncated
    env.close()
    jump = env.settle_ticks + 1  # the jump's EXTENSION is logged after the first tick from the jump
    return [(int(tick) - jump, str(phase)) for tick, phase in info["events"]], float(info["hop_lifts"][0])


def bus_hop(loaded, out_dir: Path):
    """The runtime's hop over a ``virtual`` CAN bus in lockstep with the sim-leg: (ticks after the jump, phase)
    of each phase change read back from its trace CSV, the highest foot point the leg saw [m], and the
    runtime's :class:`~vllsa_gym.deploy.runtime.RunResult`.  The frame log and trace go to ``out_dir``."""
    from vllsa_gym.deploy.logs import TRACE_FILE, read_trace
    from vllsa_gym.deploy.runtime import RuntimeConfig
    from vllsa_gym.deploy.safety import SafetyLimits
    from vllsa_gym.deploy.sim_run import run_on_sim_leg

    config = RuntimeConfig(listen_time=0.0, session_id=SESSION, fault_hold_time=0.01,
                           limits=SafetyLimits(angle_margin=math.radians(ANGLE_MARGIN_DEG),
                                               enable_answers=ENABLE_ANSWERS))
    result, stats = run_on_sim_leg(loaded, config, out_dir)
    trace = out_dir / TRACE_FILE
    changes, previous = [], None
    jump = result.jump_tick if result.jump_tick is not None else math.inf
    for row in read_trace(trace):
        tick = int(row["tick"])
        if tick >= jump and row["phase"] != previous:
            changes.append((tick - result.jump_tick, row["phase"]))
        previous = row["phase"]
    return changes, float(stats.max_foot_height), result


def compare_hops(name: str, env_changes, env_lift: float, bus_changes, bus_lift: float, result) -> RobotPathResult:
    """The verdict on two hops (see the module docstring for the tolerances)."""
    from vllsa_gym.deploy.runtime import Outcome

    report = RobotPathResult(name, True, False, "", list(env_changes), list(bus_changes), env_lift, bus_lift,
                             outcome=result.outcome.name)
    phases, env_phases = [p for _, p in bus_changes], [p for _, p in env_changes]
    if phases == env_phases:
        report.max_tick_error = max((abs(t - e) for (t, _), (e, _) in zip(bus_changes, env_changes)), default=0)
    report.lift_rel_error = abs(bus_lift - env_lift) / abs(env_lift) if env_lift else math.inf
    if result.outcome is not Outcome.COMPLETED or result.faults:
        report.reason = f"the runtime ended {result.outcome.name}: {result.detail}"
    elif phases != env_phases:
        report.reason = f"phases on the bus {phases}, in the env {env_phases}"
    elif report.max_tick_error > TICK_TOLERANCE:
        worst = max(zip(bus_changes, env_changes), key=lambda c: abs(c[0][0] - c[1][0]))
        report.reason = (f"{worst[0][1]} entered {worst[0][0]} ticks after the jump on the bus, {worst[1][0]} in "
                         f"the env (allowed: ±{TICK_TOLERANCE})")
    elif not report.lift_rel_error <= LIFT_RTOL:
        report.reason = (f"foot lift {bus_lift:.4f} m on the bus, {env_lift:.4f} m in the env "
                         f"({100 * report.lift_rel_error:.2f} %, allowed {100 * LIFT_RTOL:g} %)")
    else:
        report.passed = True
    return report


def check_robot_path(policy, out_dir: Path | None = None) -> RobotPathResult:
    """Run ``policy`` (a ``policy.json``/stem path, a built-in name, or a
    :class:`~vllsa_gym.deploy.policies.LoadedPolicy`) in the env and on the robot path; compare the hops.

    ``out_dir``: where the bus run's frame log and trace go (default: a temporary folder, removed).
    """
    from vllsa_gym.deploy.policies import LoadedPolicy, load_policy

    loaded = policy if isinstance(policy, LoadedPolicy) else load_policy(policy)
    if importlib.util.find_spec("can") is None:  # the deploy extra's python-can: the virtual bus
        return RobotPathResult(loaded.name, False, None, 'python-can is not installed; valid: '
                               'pip install "vllsa-gym[deploy]" to check the robot path')
    if loaded.gains not in ROBOT_PATH_GAINS:
        return RobotPathResult(loaded.name, False, None,
                               f"gain set {loaded.gains!r}: the deploy side runs only {list(ROBOT_PATH_GAINS)} "
                               "(its sim-leg and runtime are the in-place leg; there is no boom on the robot side)")
    env_changes, env_lift = env_hop(loaded)
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="vllsa-robot-check-") as tmp:
            bus_changes, bus_lift, result = bus_hop(loaded, Path(tmp))
    else:
        bus_changes, bus_lift, result = bus_hop(loaded, Path(out_dir))
    return compare_hops(loaded.name, env_changes, env_lift, bus_changes, bus_lift, result)


__all__ = ["RobotPathResult", "bus_hop", "check_robot_path", "compare_hops", "env_hop"]
