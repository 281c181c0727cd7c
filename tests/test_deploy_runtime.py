"""The deploy runtime: same hop over the bus as in the env, faults → safe stop, fuzzing, two processes.

In-process runs use python-can's ``virtual`` interface with the simulated leg
in lockstep, stepped from the controller's clock (one thread, deterministic).
Two-process runs use the ``serial`` interface over a socat pty pair; they are
skipped where socat or pyserial is missing.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vllsa_gym.deploy.bus import BusConfigError, bus_kwargs
from vllsa_gym.deploy.logs import FrameLog, TraceLog, read_events, read_trace
from vllsa_gym.deploy.policies import (
    ActionMapping,
    ConstantPolicy,
    LoadedPolicy,
    PolicyFileError,
    VsPolicy,
    load_policy,
    save_mlp,
)
from vllsa_gym.deploy.protocol import EstopReason, NodeId, NodeState, VllsaDbcProtocol
from vllsa_gym.deploy.runtime import (
    EXIT_FAULT,
    EXIT_STARTUP,
    DeployRuntime,
    Outcome,
    RuntimeConfig,
    run_phases_hopped,
)
from vllsa_gym.deploy.safety import FaultReason, SafetyLimits
from vllsa_gym.deploy.sim_leg import SimLeg
from vllsa_gym.deploy.timing import RealtimeClock, SteppedClock
from vllsa_gym.observation import OBS_SIZE, build_observation
from vllsa_gym.phases import Phase, PhaseDetectorParams

from test_sim_leg import StubPlant  # noqa: E402  (tests/ is on sys.path under pytest's rootdir conftest-less mode)

SESSION = 7
SAFE_STOP_TICKS = 5
"""The issue's bound: safe stop within 5 ticks (5 ms) of detection."""
COMMAND_ID = 0x100
FAULT_TICK = 400
"""Plant tick at which faults are injected (after the jump)."""
JUMP_TICK = SafetyLimits().enable_answers + 300
"""Tick of the jump command: enable once every node answered ``enable_answers`` commands, then 0.3 s settle."""


# --------------------------------------------------------------------------- helpers


class Pair:
    """Controller runtime and simulated leg on one virtual channel, stepped in one thread."""

    def __init__(self, tmp_path: Path, policy="vs", faults=(), plant=None, config: RuntimeConfig | None = None,
                 extra_hook=None):
        channel = f"deploy-{uuid.uuid4()}"
        self.ctl_bus = can.Bus(interface="virtual", channel=channel)
        self.leg_bus = can.Bus(interface="virtual", channel=channel)
        self.op_bus = can.Bus(interface="virtual", channel=channel)
        self.sim = SimLeg(self.leg_bus, "lockstep", faults, plant=plant)
        loaded = load_policy(policy) if isinstance(policy, (str, Path)) else policy
        self.extra_hook = extra_hook

        def hook():
            if self.extra_hook is not None:
                self.extra_hook(self)
            self.sim.poll()

        self.asc = tmp_path / "frames.asc"
        self.csv = tmp_path / "trace.csv"
        self.runtime = DeployRuntime(
            self.ctl_bus, loaded, SteppedClock(hook),
            config or RuntimeConfig(listen_time=0.0, session_id=SESSION, fault_hold_time=0.01),
            FrameLog(self.asc), TraceLog(self.csv))

    def run(self):
        try:
            return self.runtime.run()
        finally:
            for bus in (self.ctl_bus, self.leg_bus, self.op_bus):
                bus.shutdown()


def command_enables(asc: Path) -> list[int]:
    """The enable bit of every COMMAND the controller sent, in order (COMMAND k = tick k)."""
    message = VllsaDbcProtocol().db.get_message_by_name("COMMAND")
    return [int(message.decode(bytes(m.data), decode_choices=False)["enable"])
            for m in can.ASCReader(str(asc)) if m.arbitration_id == COMMAND_ID and not m.is_rx]


def first_disable_after_enable(enables: list[int]) -> int:
    """Tick of the first disabled command after the leg had been enabled."""
    first_on = enables.index(1)
    return first_on + enables[first_on:].index(0)


def env_vs_reference():
    """Foot lift and highest hip point [m] of VS in the env (controller + plant per tick, as hop_env does)."""
    gym = pytest.importorskip("gymnasium")
    import vllsa_gym.envs  # noqa: F401 - registers the ids

    env = gym.make("vllsa_gym/InPlaceHop-v0", decimation=1, reset_noise_scale=0.0).unwrapped
    policy = VsPolicy()
    obs, info = env.reset(seed=0)
    hip_max, done = info["hip_height"], False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        hip_max = max(hip_max, info["hip_height"])
        done = terminated or truncated
    env.close()
    return info["hop_lifts"][0], hip_max


# --------------------------------------------------------------------------- observation and policies


def test_observation_handles_bad_values():
    weird = build_observation(np.nan, 5e3, -np.inf, 0, 0, 0, 0, 0, Phase.LANDING, 0.25)
    assert weird.shape == (OBS_SIZE,) and weird.dtype == np.float32
    assert weird[0] == 0.0 and weird[1] == 1e3 and weird[2] == -1e3 and weird[8 + Phase.LANDING] == 1.0
    with pytest.raises(ValueError, match="phase=9 is not valid"):
        build_observation(0, 0, 0, 0, 0, 0, 0, 0, 9, 0)


def test_action_mapping_decodes_each_mode():
    low, high = 0.03, 0.07
    assert ActionMapping("binary", low, high).decode(0).slider_target == low
    assert ActionMapping("binary", low, high).decode(1).slider_target == high
    levels = ActionMapping("levels", low, high, 5)
    assert [levels.decode(k).slider_target for k in range(5)] == pytest.approx([0.03, 0.04, 0.05, 0.06, 0.07])
    cont = ActionMapping("continuous", low, high)
    assert [cont.decode(np.array([u])).slider_target for u in (-1.0, 0.0, 1.0, 7.0)] == pytest.approx(
        [low, 0.05, high, high])  # clipped to [-1, 1]
    t = ActionMapping("stiffness+vmc", low, high, vmc_residual=0.05).decode(np.array([1.0, 0.5, -1.0, 0.2]))
    assert (t.slider_target, t.dh_extend, t.dh_retract, t.dd) == pytest.approx((high, 0.025, -0.05, 0.01))
    with pytest.raises(ValueError, match=r"valid: an integer in \[0, 1\]"):
        ActionMapping("binary", low, high).decode(2)


def _vs_mlp(tmp_path: Path) -> Path:
    """An MLP (15 → 1, tanh-free) that is the VS schedule: +1 (high) except in RETRACTION."""
    w = np.zeros((OBS_SIZE, 1))
    w[8 + Phase.RETRACTION, 0] = -4.0
    b = np.array([2.0])
    npz, meta = save_mlp(tmp_path / "vs_mlp", [(w, b)], np.zeros(OBS_SIZE), np.ones(OBS_SIZE), "continuous",
                         decimation=1)
    return meta


def test_builtin_and_file_policies(tmp_path):
    for name, mode in (("vs", "binary"), ("chs", "binary"), ("cls", "binary")):
        assert load_policy(name).mode == mode
    obs = np.zeros(OBS_SIZE, dtype=np.float32)
    assert load_policy("chs").policy.act(obs) == 1 and load_policy("cls").policy.act(obs) == 0
    meta = _vs_mlp(tmp_path)
    mlp = load_policy(meta)
    assert mlp.decimation == 1 and mlp.mode == "continuous"
    assert load_policy(meta.with_suffix(".npz")).name == load_policy(meta.with_suffix("")).name == "vs_mlp"
    vs = VsPolicy()
    for phase in Phase:
        obs = build_observation(0.8, 1.6, 0, 0, 0.05, 0.05, 0, 0, phase, 0.0)
        assert (mlp.policy.act(obs)[0] > 0) == bool(vs.act(obs)), phase


def test_policy_file_errors_name_the_file_and_what_is_valid(tmp_path):
    with pytest.raises(PolicyFileError, match=r"neither a built-in name nor a file; valid: one of \['vs'"):
        load_policy(tmp_path / "nothing")
    meta = _vs_mlp(tmp_path)
    npz = meta.with_suffix(".npz")
    good_meta = meta.read_text()
    meta.write_text("{not json")
    with pytest.raises(PolicyFileError, match="is not valid JSON"):
        load_policy(meta)
    meta.write_text(json.dumps({**json.loads(good_meta), "format": "onnx"}))
    with pytest.raises(PolicyFileError, match="valid: format 'vllsa-mlp' version 1"):
        load_policy(meta)
    meta.write_text(good_meta)
    np.savez(npz, w0=np.array([object()], dtype=object), b0=np.zeros(1))
    with pytest.raises(PolicyFileError, match="pickled objects"):
        load_policy(meta)
    np.savez(npz, w0=np.zeros((OBS_SIZE + 1, 1)), b0=np.zeros(1))
    with pytest.raises(PolicyFileError, match=r"w0 has shape \(16, 1\).*valid: \(15, n\)"):
        load_policy(meta)
    np.savez(npz, w0=np.full((OBS_SIZE, 1), np.nan), b0=np.zeros(1))
    with pytest.raises(PolicyFileError, match="NaN or inf"):
        load_policy(meta)
    npz.write_bytes(b"garbage")
    with pytest.raises(PolicyFileError, match="not a readable .npz"):
        load_policy(meta)
    npz.unlink()
    with pytest.raises(PolicyFileError, match="vs_mlp.npz is missing"):
        load_policy(meta)


def test_bus_settings_errors():
    with pytest.raises(BusConfigError, match="CAN interface 'bogus' is not valid; valid: .*socketcan.*virtual"):
        bus_kwargs("bogus", "x")
    with pytest.raises(BusConfigError, match="does not exist"):
        bus_kwargs(config_file="/nonexistent/can.ini")
    assert bus_kwargs() == {"interface": "socketcan", "channel": "can0"}
    assert bus_kwargs("serial", "/dev/pts/3")["timeout"] == 0.0


def test_bus_config_file(tmp_path):
    ini = tmp_path / "can.ini"
    ini.write_text("[default]\ninterface = pcan\nchannel = PCAN_USBBUS1\n")
    assert bus_kwargs(config_file=ini) == {"interface": "pcan", "channel": "PCAN_USBBUS1", "bitrate": 1_000_000}
    assert bus_kwargs("virtual", "t", config_file=ini)["interface"] == "virtual"


# --------------------------------------------------------------------------- the hop over the bus


@pytest.mark.slow
def test_vs_over_the_bus_hops_like_the_env(tmp_path):
    pytest.importorskip("mujoco")
    lift_env, hip_env = env_vs_reference()
    pair = Pair(tmp_path)
    result = pair.run()
    assert result.outcome is Outcome.COMPLETED, result.detail
    assert result.faults == [] and result.frames["malformed"] == 0
    assert run_phases_hopped(result.phases)
    stats = pair.sim.stats
    assert stats.max_foot_height == pytest.approx(lift_env, rel=0.10)
    assert stats.max_hip_height == pytest.approx(hip_env, rel=0.10)
    assert lift_env > 0.01
    enables = command_enables(pair.asc)
    assert len(enables) == result.ticks and enables[result.enabled_tick] == 1
    assert enables[-1] == 0 and first_disable_after_enable(enables) == result.safe_stop_tick
    rows = read_trace(pair.csv)
    assert len(rows) == result.ticks and {r["phase"] for r in rows} >= {p.name for p in Phase}


def test_a_completed_run_holds_the_stance_and_stops_on_the_ground(tmp_path):
    """The run completes once the last stance has been held (the phase machine's stance_hold), with the foot on
    the floor: it used to complete on the stance's first tick, which in place came in the flight of the
    landing's rebound, so the safe stop (zero torque) dropped the leg from 5 cm."""
    pytest.importorskip("mujoco")
    pair = Pair(tmp_path)
    result = pair.run()
    assert result.outcome is Outcome.COMPLETED, result.detail
    stance = [r for r in read_trace(pair.csv) if r["phase"] == "STANCE"]
    assert len(stance) >= round(PhaseDetectorParams().stance_hold / 1e-3)
    assert pair.sim.plant.foot_height() < 0.005


@pytest.mark.slow
def test_exported_mlp_runs_like_the_builtin(tmp_path):
    pytest.importorskip("mujoco")
    builtin = Pair(tmp_path / "a", policy="vs")
    builtin.run()
    mlp = Pair(tmp_path / "b", policy=_vs_mlp(tmp_path))
    result = mlp.run()
    assert result.outcome is Outcome.COMPLETED
    assert mlp.sim.stats.max_foot_height == pytest.approx(builtin.sim.stats.max_foot_height, rel=1e-6)


def _zoo_policy() -> LoadedPolicy:
    """A shipped in-place agent (trained at the env's default decimation of 20), as ``vllsa export`` wrote it."""
    from vllsa_gym.agents import runs as rf

    for run in rf.zoo_runs():
        loaded = load_policy(run / "policy.json")
        if loaded.gains == "in_place" and loaded.mode == "binary":
            assert loaded.decimation == 20
            return loaded
    pytest.skip("no in-place binary agent in agents/zoo/")


@pytest.mark.parametrize("make_policy", [
    # VS: its wait at h_e now ends when the slider arrives, before the retraction bound derived from the slider
    # model (with the round 0.3 s bound it ended on the bound, and a RETRACTION one tick late on the bus turned
    # into a lift 1.35 % above the env's); touchdown from the currents of the CAN feedback, as in the env
    lambda: LoadedPolicy("vs", VsPolicy(), "binary", decimation=20),
    lambda: LoadedPolicy("chs", ConstantPolicy(1), "binary", decimation=20),
    _zoo_policy,
], ids=["vs", "chs", "zoo-inplace-binary"])
def test_runtime_hops_as_the_env_at_decimation_20(tmp_path, make_policy):
    """Same phases with the same tick of every change (±1 tick) and the same foot lift (1 %) on the robot's
    loop over CAN as in the env, at the decimation every exported agent runs at (the check every agent's
    card records, :func:`vllsa_gym.agents.robot_check.check_robot_path`)."""
    pytest.importorskip("mujoco")
    from vllsa_gym.agents.robot_check import check_robot_path

    report = check_robot_path(make_policy(), tmp_path)
    assert report.supported and report.outcome == "COMPLETED"
    assert [phase for _, phase in report.env_changes] == ["EXTENSION", "RETRACTION", "EXTEND_BACK", "LANDING",
                                                          "STANCE"]
    assert [phase for _, phase in report.bus_changes] == [phase for _, phase in report.env_changes]
    assert report.max_tick_error <= 1
    assert report.bus_lift == pytest.approx(report.env_lift, rel=0.01)
    assert report.passed, report.reason


# --------------------------------------------------------------------------- faults → safe stop


class NanPolicy:
    """VS, then NaN from the ``after``-th call on."""

    def __init__(self, after: int):
        self.vs, self.after, self.calls = VsPolicy(), after, 0

    def reset(self):
        self.calls = 0

    def act(self, obs):
        self.calls += 1
        return float("nan") if self.calls > self.after else self.vs.act(obs)


def _estop_at(tick: int):
    proto = VllsaDbcProtocol()

    def inject(pair: Pair):
        if pair.runtime.tick == tick:
            pair.op_bus.send(proto.encode_estop(NodeId.OPERATOR, EstopReason.BUTTON))
    return inject


FAULT_CASES = {
    "drop": dict(faults=[f"drop@{FAULT_TICK}"], reason=FaultReason.STALE_FEEDBACK),
    "delay": dict(faults=[f"delay@{FAULT_TICK}:6"], reason=FaultReason.STALE_FEEDBACK),
    "silence": dict(faults=[f"silence@{FAULT_TICK}"], reason=FaultReason.STALE_FEEDBACK),
    "corrupt": dict(faults=[f"corrupt@{FAULT_TICK}:50"], reason=FaultReason.MALFORMED_FEEDBACK),
    "estop": dict(hook=_estop_at(FAULT_TICK), reason=FaultReason.ESTOP),
    "nan_policy": dict(policy=LoadedPolicy("nan", NanPolicy(FAULT_TICK - JUMP_TICK), "binary"),
                       reason=FaultReason.NON_FINITE),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(FAULT_CASES))
def test_every_fault_gives_a_safe_stop_within_5_ticks(tmp_path, case):
    spec = FAULT_CASES[case]
    plant = None if "mujoco" in sys.modules or _has_mujoco() else StubPlant()
    pair = Pair(tmp_path, policy=spec.get("policy", "vs"), faults=spec.get("faults", ()), plant=plant,
                extra_hook=spec.get("hook"))
    result = pair.run()
    assert result.outcome is Outcome.FAULT and result.exit_code == EXIT_FAULT, result.detail
    fault = result.faults[0]
    assert fault.reason is spec["reason"], fault
    detected = fault.tick
    assert FAULT_TICK <= detected + 1 <= FAULT_TICK + SAFE_STOP_TICKS, (case, detected)
    enables = command_enables(pair.asc)
    stop = first_disable_after_enable(enables)
    assert stop == result.safe_stop_tick
    assert 0 <= stop - detected <= SAFE_STOP_TICKS
    assert all(e == 0 for e in enables[stop:])
    events = [text for _, text in read_events(pair.asc)]
    assert any(f"tick={detected} fault {spec['reason'].value}" in e for e in events), events
    print(f"{case}: injected at plant tick {FAULT_TICK}, detected at tick {detected}, "
          f"disable frame at tick {stop} ({stop - detected} ticks after detection)")


def _has_mujoco() -> bool:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.slow
def test_exception_in_the_loop_sends_the_safe_command_then_raises(tmp_path):
    class Boom(VsPolicy):
        def act(self, obs):
            raise RuntimeError("policy exploded")

    pair = Pair(tmp_path, policy=LoadedPolicy("boom", Boom(), "binary"), plant=StubPlant(),
                config=RuntimeConfig(listen_time=0.0, session_id=SESSION, settle_time=0.01))
    with pytest.raises(RuntimeError, match="policy exploded"):
        pair.run()
    enables = command_enables(pair.asc)
    assert 1 in enables and enables[-1] == 0
    assert pair.runtime.outcome is Outcome.ERROR


def test_startup_without_a_leg_never_enables(tmp_path):
    channel = f"lonely-{uuid.uuid4()}"
    bus = can.Bus(interface="virtual", channel=channel)
    asc = tmp_path / "frames.asc"
    runtime = DeployRuntime(bus, load_policy("vs"), SteppedClock(lambda: None),
                            RuntimeConfig(listen_time=0.0, session_id=SESSION, startup_timeout=0.02),
                            FrameLog(asc))
    result = runtime.run()
    bus.shutdown()
    assert result.outcome is Outcome.STARTUP_FAILED and result.exit_code == EXIT_STARTUP
    assert "no fresh feedback from HIP, KNEE, SLIDER" in result.detail
    assert set(command_enables(asc)) == {0}


@pytest.mark.slow
def test_startup_refuses_a_knee_out_of_range(tmp_path):
    pair = Pair(tmp_path, plant=StubPlant(theta_K=2.5),
                config=RuntimeConfig(listen_time=0.0, session_id=SESSION, startup_timeout=0.02))
    result = pair.run()
    assert result.outcome is Outcome.STARTUP_FAILED
    assert "enable refused: KNEE angle 2.5000 rad outside" in result.detail
    assert set(command_enables(pair.asc)) == {0}


@pytest.mark.slow
def test_another_controller_on_the_bus_is_refused(tmp_path):
    pair = Pair(tmp_path, plant=StubPlant(),
                config=RuntimeConfig(listen_time=0.05, session_id=SESSION))
    other = VllsaDbcProtocol()
    pair.op_bus.send(other.encode_heartbeat(NodeId.CONTROLLER, NodeState.ACTIVE, SESSION + 1))
    result = pair.run()
    assert result.outcome is Outcome.STARTUP_FAILED
    assert "another controller is on the bus" in result.detail and "session 8" in result.detail


@pytest.mark.slow
def test_sigint_flag_stops_with_the_safe_command(tmp_path):
    def stop_at_350(pair: Pair):
        if pair.runtime.tick == 350:
            pair.runtime.request_stop(signal.SIGINT)

    pair = Pair(tmp_path, plant=StubPlant(), extra_hook=stop_at_350)
    result = pair.run()
    assert result.outcome is Outcome.SIGNAL and result.exit_code == 0 and "SIGINT" in result.detail
    enables = command_enables(pair.asc)
    assert first_disable_after_enable(enables) == 350 == result.safe_stop_tick


# --------------------------------------------------------------------------- fuzzing


_frames = st.lists(
    st.builds(
        lambda arb, ext, data, dlc_delta, remote: can.Message(
            arbitration_id=arb if ext else arb & 0x7FF, is_extended_id=ext, data=data,
            dlc=max(0, min(8, len(data) + dlc_delta)), is_remote_frame=remote),
        st.one_of(st.sampled_from([0x010, 0x100, 0x110, 0x111, 0x112, 0x701, 0x702, 0x703, 0x704, 0x705]),
                  st.integers(0, 0x1FFFFFFF)),
        st.booleans(), st.binary(min_size=0, max_size=8), st.integers(-1, 1), st.booleans()),
    min_size=1, max_size=40)


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frames=_frames, at=st.integers(0, 20))
def test_fuzzed_frames_never_crash_the_loop(tmp_path_factory, frames, at):
    tmp = tmp_path_factory.mktemp("fuzz")
    ticks = 40
    queue = list(frames)

    def inject(pair: Pair):
        if pair.runtime.tick >= at and queue:
            for msg in queue[:4]:
                pair.op_bus.send(msg)
            del queue[:4]

    pair = Pair(tmp, plant=StubPlant(), extra_hook=inject,
                config=RuntimeConfig(listen_time=0.0, session_id=SESSION, settle_time=0.005, max_time=ticks * 1e-3,
                                     fault_hold_time=0.005))
    result = pair.run()
    assert result.outcome in (Outcome.COMPLETED, Outcome.FAULT, Outcome.STARTUP_FAILED)
    assert result.frames["sent"] >= result.ticks
    enables = command_enables(pair.asc)
    assert len(enables) == result.ticks and enables[-1] == 0


# --------------------------------------------------------------------------- imports and processes


@pytest.mark.slow
def test_deploy_imports_without_mujoco_torch_or_gymnasium():
    code = (
        "import sys\n"
        "for name in ('mujoco', 'torch', 'gymnasium', 'stable_baselines3'):\n"
        "    sys.modules[name] = None\n"
        "import can\n"
        "from vllsa_gym.deploy import runtime, policies, timing, logs, bus, cli\n"
        "from vllsa_gym.cli import build_parser\n"
        "build_parser().parse_args(['deploy', '--policy', 'vs'])\n"
        "b = can.Bus(interface='virtual', channel='x')\n"
        "rt = runtime.DeployRuntime(b, policies.load_policy('vs'), timing.SteppedClock(lambda: None),"
        " runtime.RuntimeConfig(listen_time=0, startup_timeout=0.003))\n"
        "print(rt.run().outcome.value)\n"
        "b.shutdown()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "startup_failed"


def _vllsa(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "vllsa_gym.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **kwargs)


@pytest.mark.slow
def test_deploy_cli_bad_values_exit_2(tmp_path):
    for args, message in ((["--policy", "nope"], "neither a built-in name nor a file"),
                          (["--policy", "vs", "--interface", "bogus"], "CAN interface 'bogus' is not valid"),
                          (["--policy", "vs", "--config", str(tmp_path / "none.ini")], "does not exist")):
        proc = _vllsa("deploy", *args)
        out, _ = proc.communicate(timeout=60)
        assert proc.returncode == 2 and message in out, out


def _start_sim_leg(channel: Path):
    pytest.importorskip("mujoco")
    return _vllsa("sim-leg", "--interface", "serial", "--channel", str(channel), "--clock", "lockstep")


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    return out


@pytest.mark.slow
def test_two_processes_over_serial_hop(pty_pair, tmp_path):
    a, b = pty_pair
    leg = _start_sim_leg(b)
    try:
        # the controller on the buffered serial bus, the leg on python-can's own: the same wire format
        deploy = _vllsa("deploy", "--policy", "vs", "--interface", "vllsa_serial", "--channel", str(a), "--clock",
                        "lockstep", "--startup-timeout", "20", "--max-time", "30", "--lockstep-timeout", "0.5",
                        "--log-dir", str(tmp_path / "run"))
        out, _ = deploy.communicate(timeout=120)
    finally:
        leg_out = _stop(leg)
    assert deploy.returncode == 0, out + leg_out
    assert "outcome: completed" in out
    rows = read_trace(tmp_path / "run" / "trace.csv")
    phases = [r["phase"] for r in rows]
    assert run_phases_hopped([p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]])
    knee = [float(r["theta_K"]) for r in rows if r["stage"] == "hop"]
    assert max(knee) - min(knee) > 0.1  # the leg extended and retracted
    assert "foot lift" in leg_out
    enables = command_enables(tmp_path / "run" / "frames.asc")
    assert enables.count(1) > 1000 and enables[-1] == 0


@pytest.mark.slow
def test_sigterm_to_deploy_subprocess_sends_the_safe_command(pty_pair, tmp_path):
    a, b = pty_pair
    leg = _start_sim_leg(b)
    run = tmp_path / "run"
    try:
        deploy = _vllsa("deploy", "--policy", "vs", "--interface", "serial", "--channel", str(a), "--clock",
                        "lockstep", "--startup-timeout", "20", "--n-hops", "50", "--max-time", "60",
                        "--log-dir", str(run))
        trace = run / "trace.csv"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # wait until it runs armed (the trace is flushed each second)
            if trace.exists() and any(r["stage"] == "hop" for r in read_trace(trace)):
                break
            time.sleep(0.2)
        sent = time.time()
        deploy.send_signal(signal.SIGTERM)
        out, _ = deploy.communicate(timeout=60)
    finally:
        _stop(leg)
    assert deploy.returncode == 0, out
    assert "outcome: signal: stopped by SIGTERM" in out
    enables = command_enables(run / "frames.asc")
    stop = first_disable_after_enable(enables)
    assert all(e == 0 for e in enables[stop:])
    events = read_events(run / "frames.asc")
    assert any("safe stop (signal): stopped by SIGTERM" in text for _, text in events)
    commands = [m for m in can.ASCReader(str(run / "frames.asc")) if m.arbitration_id == COMMAND_ID]
    detected_at, text = next((t, text) for t, text in events if "SIGTERM received at" in text)
    received = float(text.rsplit(" ", 1)[1])
    latency = commands[stop].timestamp - detected_at  # both relative to the log's start
    print(f"SIGTERM: kill -> handler {(received - sent) * 1e3:.2f} ms, detection -> disable frame "
          f"{latency * 1e3:.2f} ms, disable frame at tick {stop}")
    assert f"tick={stop} SIGTERM received" in text
    if os.environ.get("VLLSA_STRICT_TIMING"):
        assert latency < SAFE_STOP_TICKS * 1e-3


def test_realtime_clock_counts_skipped_periods():
    clock = RealtimeClock(period_s=1e-3, spin_window_s=1e-4)
    clock.start()
    assert clock.wait() >= 0
    time.sleep(0.0055)
    late = clock.wait()
    assert late >= 4_000_000 and clock.skipped >= 4


@pytest.mark.slow
def test_realtime_priority_and_pin_stay_with_the_loop():
    """A process started by the loop (a viewer, the sim-leg) runs under the normal scheduler, and
    ``other_cpus`` names where to move it.  Checked in a subprocess, so pytest keeps its own scheduler."""
    code = (
        "import os, subprocess, sys\n"
        "from vllsa_gym.deploy.timing import apply_realtime\n"
        "allowed = os.sched_getaffinity(0)\n"
        "r = apply_realtime(1, -1)\n"
        "child = subprocess.run([sys.executable, '-c', 'import os; print(os.sched_getscheduler(0))'],"
        " capture_output=True, text=True).stdout.strip()\n"
        "print(r.fifo, os.sched_getscheduler(0) & 0xFF == os.SCHED_FIFO, child == str(os.SCHED_OTHER),"
        " r.other_cpus == frozenset(allowed) - os.sched_getaffinity(0))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    if out[0] != "True":
        pytest.skip("SCHED_FIFO not permitted here (CI runs as root, where it is)")
    assert out == ["True", "True", "True", "True"]


@pytest.mark.slow
def test_rerun_feed_logs_the_trace_of_a_run(tmp_path):
    """`vllsa deploy --rerun FILE.rrd`: the trace of a real (lockstep) run, read back with rerun's reader."""
    pytest.importorskip("rerun")
    from vllsa_gym.deploy.rerun_feed import TraceFeed
    from vllsa_gym.envs.rerun_log import read_recording

    pair = Pair(tmp_path)
    feed = TraceFeed(pair.csv, save=str(tmp_path / "live.rrd")).start()
    result = pair.run()
    feed.stop()
    assert feed.rows_logged == result.ticks == len(read_trace(pair.csv))
    summary = read_recording(tmp_path / "live.rrd")
    knee = [path for path in summary.samples if path.startswith("/robot/") and path.endswith("theta_K")]
    assert knee and summary.samples[knee[0]] == result.ticks


def test_deploy_rejects_a_bad_rerun_target(tmp_path):
    from vllsa_gym.cli import main

    assert main(["deploy", "--policy", "vs", "--interface", "virtual", "--channel", "x",
                 "--rerun", "viewer", "--log-dir", str(tmp_path)]) == 2
