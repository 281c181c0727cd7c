"""What the plant model predicts the leg answered in a logged run, block by block (docs/sysid.md).

An open-loop replay of a whole run diverges from the log even with the parameters that made it (the leg in
stance is held by the controller, which is not in the replay; from the 0.1 mrad of the encoders' resolution
its angles drift to 0.1 rad by the first landing), so the prediction splits the plant into the parts whose
replay stays on the log, each driven by the logged signals it depends on:

* ``currents``: the joint drives' currents over the whole run, I = sat(τ_cmd, ω)/k_t with ω the joint rate
  the tick starts from (the previous answer's), zero while not enabled (:class:`~vllsa_gym.joint_motor.JointMotor`:
  k_t and, through the torque-speed line at high speed, R);
* ``slider``: the slider drive over the whole run (:class:`~vllsa_gym.slider.SliderDrive`), its spring load
  from the logged knee angle, restarted from the logged position whenever it rests (a move's replayed
  stop, within the drive's tolerance of its target, would otherwise carry into the next move): position
  and stiffness-motor current (its friction law, the lever arms);
* ``flight``: the rigid-body leg in MuJoCo (:class:`~vllsa_gym.envs.plant.LegPlant`) over windows of
  :data:`WINDOW_TICKS` ticks inside each flight (phases RETRACTION and EXTEND_BACK of the run's trace, less
  :data:`FLIGHT_MARGIN_TICKS` at each end), each restarted from the logged joint state with the foot clear
  of the floor (the rail's height is not measured; in flight the joints do not depend on it), the rail
  moving at the window's :attr:`RunData.rail_velocity` (not measured either, but the rail's damping couples
  it into the joints: the fit estimates it per window) and the spring's slider at its logged position every
  tick: joint angles and rates (damping, friction, masses).

:func:`predict` fills a run's (n, 8) array of :data:`~vllsa_gym.sysid.deploy_log.SIGNALS` with each block's
prediction and NaN where no block predicts (row 0, the joint signals outside the flight windows).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from vllsa_gym.deploy.logs import TRACE_FILE, read_trace
from vllsa_gym.deploy.sim_leg import SLIDER_SUPPLY_V
from vllsa_gym.deploy.timing import TICK_PERIOD_S
from vllsa_gym.envs.plant import LegPlant
from vllsa_gym.envs.plant_params import PlantParams
from vllsa_gym.slider import SliderDrive
from vllsa_gym.sysid.deploy_log import SIGNALS, LogError, LoggedRun

BLOCKS = {
    "currents": ("current_hip", "current_knee"),
    "slider": ("slider_x", "current_slider"),
    "flight": ("theta_H", "theta_K", "dtheta_H", "dtheta_K"),
}
"""Each block's predicted signals."""
FLIGHT_PHASES = ("RETRACTION", "EXTEND_BACK")
"""Phases of the trace in which the foot is off the floor (lift-off to touchdown)."""
FLIGHT_MARGIN_TICKS = 5
"""Ticks left out at each end of a flight: the phase machine sees lift-off and touchdown a few ticks late."""
WINDOW_TICKS = 25
"""Length of one flight window [ticks]: long enough for damping to show in the rates, short enough that the
open-loop replay stays on the log."""
FLIGHT_LIFT = 0.4
"""Height of the foot above the floor at the start of a flight window [m]: clear of it for the window with the
leg fully extended, below the rail's upper stop."""
_COL = {name: k for k, name in enumerate(SIGNALS)}


@dataclass(frozen=True)
class RunData:
    """A logged run with the flight windows read from its trace."""

    run: LoggedRun
    windows: tuple[tuple[int, int], ...]
    """(first, end) tick of each flight window: the replay starts from the answer of ``first`` and predicts
    ``first + 1`` to ``end − 1``."""
    rail_velocity: tuple[float, ...] = ()
    """The rail's upward velocity at the start of each window [m/s] (a nuisance value the fit estimates;
    empty: 0 in every window)."""
    predicted: dict = field(default_factory=dict)
    """Block name -> (n, its signals) bool array of the ticks it predicts with the default plant (the fit's
    residual keeps these whatever the parameters)."""


def flight_windows(run: LoggedRun) -> tuple[tuple[int, int], ...]:
    """The flight windows of ``run`` from the phases of its trace (``trace.csv`` beside the frame log).

    Raises:
        LogError: no trace beside the frame log, or one without the run's ticks.
    """
    path = Path(run.path).with_name(TRACE_FILE)
    if not path.is_file():
        raise LogError(f"log {run.path!r} has no {TRACE_FILE} beside it; valid: a vllsa deploy --log-dir folder "
                       "(the frame log and the trace)")
    phases = {}
    for row in read_trace(path):
        try:
            phases[int(row["tick"])] = row["phase"]
        except (KeyError, TypeError, ValueError):
            raise LogError(f"trace {str(path)!r} is not a vllsa deploy trace (row {row!r}); valid: the trace of "
                           "the same run") from None
    if run.ticks - 1 not in phases:
        raise LogError(f"trace {str(path)!r} ends before tick {run.ticks - 1} of its frame log; valid: the trace "
                       "of the same run")
    flying = np.array([phases.get(k) in FLIGHT_PHASES for k in range(run.ticks)])
    windows, k = [], 0
    while k < run.ticks:
        if not flying[k]:
            k += 1
            continue
        end = k
        while end < run.ticks and flying[end]:
            end += 1
        first, last = k + FLIGHT_MARGIN_TICKS, end - FLIGHT_MARGIN_TICKS
        windows += [(s, s + WINDOW_TICKS + 1) for s in range(first, last - WINDOW_TICKS, WINDOW_TICKS)]
        k = end
    return tuple(windows)


def load_run(path) -> RunData:
    """A deploy log read for the fit (:func:`~vllsa_gym.sysid.deploy_log.read_run` and its flight windows)."""
    from vllsa_gym.sysid.deploy_log import read_run

    run = read_run(path)
    data = RunData(run, flight_windows(run))
    prediction = predict(data)
    return replace(data, predicted={block: np.isfinite(prediction[:, [_COL[n] for n in names]])
                                    for block, names in BLOCKS.items()})


def predict(data: RunData, plant_params: PlantParams | None = None, blocks=tuple(BLOCKS)) -> np.ndarray:
    """The model's prediction of ``data``'s signals by ``blocks`` (:data:`BLOCKS`), shape (n, 8), NaN where no
    block predicts."""
    plant = LegPlant("inplace", control_dt=TICK_PERIOD_S, plant_params=plant_params)
    out = np.full_like(data.run.signals, np.nan)
    for block in blocks:
        _PREDICTORS[block](data, plant, out)
    return out


def _enabled(run: LoggedRun) -> np.ndarray:
    return run.commands[:, 3] > 0


def _currents(data: RunData, plant: LegPlant, out: np.ndarray) -> None:
    run = data.run
    enabled = _enabled(run)[1:]
    for k, drive, rate in ((0, plant.hip_motor, "dtheta_H"), (1, plant.knee_motor, "dtheta_K")):
        tau = np.where(enabled, drive.saturate(run.commands[1:, k], run.signals[:-1, _COL[rate]]), 0.0)
        out[1:, _COL[("current_hip", "current_knee")[k]]] = drive.current(tau)


def _slider(data: RunData, plant: LegPlant, out: np.ndarray) -> None:
    run = data.run
    x_col, i_col = _COL["slider_x"], _COL["current_slider"]
    drive = SliderDrive(plant.params.spring, plant.params.slider, float(run.signals[0, x_col]))
    q = np.clip((run.signals[:, _COL["theta_K"]] - plant.theta0) / plant.ratio, 0.0, plant.q_max)
    enabled = _enabled(run)
    for k in range(1, run.ticks):
        if drive.state.direction == 0.0:  # at rest: restart from the logged position
            drive.reset(float(run.signals[k - 1, x_col]))
        x = float(drive.state.x)
        drive.step(TICK_PERIOD_S, float(run.commands[k, 2]) if enabled[k] else x, float(q[k - 1]))
        out[k, x_col] = float(drive.state.x)
        out[k, i_col] = float(drive.power) / SLIDER_SUPPLY_V


def _flight(data: RunData, plant: LegPlant, out: np.ndarray) -> None:
    run, cols = data.run, [_COL[name] for name in BLOCKS["flight"]]
    s, x_col, enabled = run.signals, _COL["slider_x"], _enabled(run)
    rail = data.rail_velocity or (0.0,) * len(data.windows)
    for (first, end), rail_velocity in zip(data.windows, rail):
        h, k, dh, dk = s[first, cols]
        plant.place(float(s[first, x_col]), float(h), float(k), float(dh), float(dk), FLIGHT_LIFT,
                    float(rail_velocity))
        for tick in range(first + 1, end):
            x = float(s[tick, x_col])
            plant.slider.reset(x)  # the spring's slider where the log has it
            tau_hip, tau_knee = run.commands[tick, :2] if enabled[tick] else (0.0, 0.0)
            sensors = plant.tick(float(tau_hip), float(tau_knee), x)
            if plant.sim_error:
                break
            out[tick, cols] = sensors.values()[:len(cols)]


_PREDICTORS = {"currents": _currents, "slider": _slider, "flight": _flight}
