"""A ``vllsa deploy`` run against the simulated leg in one process, logged as ``vllsa deploy --log-dir`` logs.

The runtime (:class:`~vllsa_gym.deploy.runtime.DeployRuntime`) and the sim-leg
(:class:`~vllsa_gym.deploy.sim_leg.SimLeg`, lockstep) share a python-can ``virtual`` bus of their own;
the frame log and the trace go to ``out_dir/frames.asc`` and ``out_dir/trace.csv``, as ``vllsa deploy
--log-dir`` names them (:data:`~vllsa_gym.deploy.logs.FRAME_LOG_STEM`, :data:`~vllsa_gym.deploy.logs.TRACE_FILE`). The robot-path
check (:mod:`vllsa_gym.agents.robot_check`) and the logs that ``vllsa sysid`` is tested on come from here.
"""

from __future__ import annotations

import uuid
from pathlib import Path

def run_on_sim_leg(policy, config, out_dir: str | Path, plant_params=None, faults=()):
    """Run ``policy`` (a :class:`~vllsa_gym.deploy.policies.LoadedPolicy`) under ``config`` (a
    :class:`~vllsa_gym.deploy.runtime.RuntimeConfig`) against a sim-leg with ``plant_params`` (a fit file,
    a dict or None: :mod:`vllsa_gym.envs.plant_params`) and ``faults`` (:class:`~vllsa_gym.deploy.sim_leg.FaultSpec`
    strings), logging to ``out_dir``.

    Returns:
        (the runtime's :class:`~vllsa_gym.deploy.runtime.RunResult`, the sim-leg's
        :class:`~vllsa_gym.deploy.sim_leg.SimLegStats`).
    """
    from vllsa_gym.deploy.bus import open_bus
    from vllsa_gym.deploy.logs import FRAME_LOG_STEM, TRACE_FILE, FrameLog, TraceLog
    from vllsa_gym.deploy.runtime import DeployRuntime
    from vllsa_gym.deploy.sim_leg import SimLeg
    from vllsa_gym.deploy.timing import SteppedClock

    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    channel = f"sim-run-{uuid.uuid4()}"
    ctl_bus, leg_bus = open_bus("virtual", channel), open_bus("virtual", channel)
    try:
        sim = SimLeg(leg_bus, "lockstep", faults=faults, plant_params=plant_params)
        result = DeployRuntime(ctl_bus, policy, SteppedClock(sim.poll), config, FrameLog(folder / f"{FRAME_LOG_STEM}.asc"),
                               TraceLog(folder / TRACE_FILE)).run()
    finally:
        ctl_bus.shutdown()
        leg_bus.shutdown()
    return result, sim.stats
