"""vllsa sysid: plant parameters, deploy logs read back, the fit's recovery of hidden parameters.

Every log here is written by the real runtime (DeployRuntime) over a python-can ``virtual`` bus against
the simulated leg (SimLeg), as agents.robot_check runs it (the ``deploy_log`` fixture of conftest.py); the
fitter gets only the log folders.
"""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import vllsa_gym.envs  # noqa: F401 - registers the ids
from vllsa_gym.envs.plant import LegPlant
from vllsa_gym.envs.plant_params import PlantParams, PlantParamsError, default_value, load_plant_params
from vllsa_gym.params import RobotParams

HIDDEN = {"hip_motor.k_t": 2.24, "knee_motor.k_t": 3.64, "hip_motor.R": 0.77, "knee_motor.R": 0.385,
          "hip.damping": 0.014, "knee.damping": 0.0065, "slider.F_c0": 92.8, "slider.mu": 3.68,
          "slider.breakaway_per_stiffness": 7.42, "hip.frictionloss": 0.12, "knee.frictionloss": 0.08}
"""The leg's hidden values: each 20-50 % off the default (k_t −20/+30 %, R +40/−30 %, damping +40/−35 %, the
slider's friction +35/−30/+30 %), and dry friction in the joints (the model's default: none)."""
FIT_LOG_TIME = 8.0
"""Length of the fitted run [s]: four hops, eight slider moves (three moves, of a 3 s run, are too few
groups to bound the slider's three friction parameters: docs/sysid.md)."""

@pytest.fixture(scope="module")
def short_log(tmp_path_factory, deploy_log):
    return deploy_log(tmp_path_factory.mktemp("short"), max_time=0.6)


# -- plant parameters -------------------------------------------------------------------------------------

def test_plant_params_reach_the_plant_and_the_model(tmp_path):
    path = tmp_path / "fit.json"
    path.write_text(json.dumps({"parameters": {"knee_motor.k_t": {"value": 3.0, "interval": 0.1},
                                               "knee.damping": 0.05, "thigh.mass": 2.0}}))
    plant = LegPlant("inplace", plant_params=load_plant_params(str(path)))
    nominal = LegPlant("inplace")
    assert plant.params.knee_motor.k_t == 3.0 and plant.params.hip_motor.k_t == nominal.params.hip_motor.k_t
    assert default_value("knee.damping", plant.params, plant.model) == 0.05
    thigh = plant.model.body("thigh").id
    scale = 2.0 / nominal.model.body_mass[thigh]
    assert plant.model.body_mass[thigh] == pytest.approx(2.0)
    np.testing.assert_allclose(plant.model.body_inertia[thigh], nominal.model.body_inertia[thigh] * scale)


def test_env_uses_plant_params_for_the_plant_only(tmp_path):
    env = gym.make("vllsa_gym/InPlaceHop-v0", plant_params={"hip_motor.R": 0.7, "hip.damping": 0.03}).unwrapped
    env.reset(seed=0)
    assert env.plant.params.hip_motor.R == 0.7 and env.controller.params.hip_motor.R == RobotParams().hip_motor.R
    assert env.plant.model.dof_damping[env.plant.model.joint("hip").dofadr[0]] == 0.03
    env.close()


def test_vector_env_gives_every_row_the_plant_params():
    import copy
    import pickle

    params = PlantParams({"knee_motor.k_t": 3.64, "knee.frictionloss": 0.08}, "fit.json")
    assert pickle.loads(pickle.dumps(params)) == params and copy.deepcopy(params) == params
    env = gym.make_vec("vllsa_gym/InPlaceHop-v0", num_envs=2, plant_params=params)
    for plant in env.get_attr("plant"):
        assert plant.params.knee_motor.k_t == 3.64 and plant.model.dof_frictionloss[plant.idx.knee_qvel] == 0.08
    env.close()


@pytest.mark.parametrize("value, fragment", [
    ({"knee.dampin": 0.1}, "'knee.dampin' is not known; valid: hip_motor.k_t"),
    ({"knee_motor.k_t": -1.0}, "knee_motor.k_t = -1.0 is not valid; valid: a finite number > 0"),
    ({"knee.damping": float("nan")}, "knee.damping = nan is not valid"),
    ("missing.json", "does not exist"),
])
def test_bad_plant_params_end_in_one_line(tmp_path, value, fragment):
    if isinstance(value, str):
        value = str(tmp_path / value)
    with pytest.raises(PlantParamsError, match=None) as info:
        gym.make("vllsa_gym/InPlaceHop-v0", plant_params=value)
    assert fragment in str(info.value) and "\n" not in str(info.value)


# -- logs read back ---------------------------------------------------------------------------------------

def test_log_is_read_tick_by_tick_and_the_default_plant_predicts_it(short_log):
    from vllsa_gym.sysid.fit import rms_per_signal
    from vllsa_gym.sysid.predict import load_run

    data = load_run(short_log)
    assert data.run.ticks > 500 and data.run.commands[:, 3].any()
    rms = rms_per_signal([data], None)
    # the plant that made the log predicts it to about a quantisation step (uniform rounding: 0.29)
    assert rms["current_hip"] < 0.5 and rms["current_knee"] < 0.5 and rms["slider_x"] < 2.0, rms
    wrong = rms_per_signal([data], PlantParams({"knee_motor.k_t": 3.5}))
    assert wrong["current_knee"] > 20 * rms["current_knee"]


def _vllsa(*args):
    return subprocess.run([sys.executable, "-m", "vllsa_gym.cli", *args], capture_output=True, text=True,
                          timeout=120)


def _run_cli(*args):
    return _vllsa("sysid", *args)


def _one_line(result, fragment):
    assert result.returncode != 0, result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert fragment in lines[0], lines[0]


def test_truncated_log_ends_in_one_line(short_log, tmp_path):
    folder = tmp_path / "cut"
    folder.mkdir()
    text = (short_log / "frames.asc").read_text()
    (folder / "frames.asc").write_text(text[:len(text) // 2])
    (folder / "trace.csv").write_text((short_log / "trace.csv").read_text())
    _one_line(_run_cli(str(folder), "--out", str(tmp_path / "f.json")), "is truncated")


@pytest.mark.parametrize("params, fragment", [("knee.stiffness", "plant parameter 'knee.stiffness' is not known"),
                                               (",", "--params ',' names no parameter")])
def test_bad_params_end_in_one_line(short_log, tmp_path, params, fragment):
    _one_line(_run_cli(str(short_log), "--out", str(tmp_path / "f.json"), "--params", params), fragment)
    assert not (tmp_path / "f.json").exists()


def test_dropped_frame_ends_in_one_line(tmp_path, deploy_log):
    folder = deploy_log(tmp_path / "drop", max_time=0.3, faults=["drop@200:1"])
    _one_line(_run_cli(str(folder), "--out", str(tmp_path / "f.json")), "(a dropped frame)")


def test_another_legs_log_ends_in_one_line(short_log, tmp_path):
    import can

    folder = tmp_path / "other"
    folder.mkdir()
    with can.Logger(str(folder / "frames.asc")) as writer:
        for k, msg in enumerate(can.LogReader(str(short_log / "frames.asc"))):
            if k == 50:  # another leg's node on the bus: an id this leg's DBC does not have
                writer.on_message_received(can.Message(arbitration_id=0x2A1, data=bytes(8), timestamp=msg.timestamp))
            writer.on_message_received(msg)
    (folder / "trace.csv").write_text((short_log / "trace.csv").read_text())
    _one_line(_run_cli(str(folder), "--out", str(tmp_path / "f.json")), "is not this leg's")


def test_bench_runs_the_plant_of_a_fit_file_and_a_missing_one_is_one_line(tmp_path):
    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps({"parameters": {n: {"value": v, "interval": None} for n, v in HIDDEN.items()}}))
    bench = ("bench", "--env", "vllsa_gym/InPlaceHop-v0", "--policy", "cHS", "--episodes", "1", "--no-zoo",
             "--no-progress")
    lifts = {}
    for name, extra in (("default", ()), ("fit", ("--env-kwarg", f"plant_params={fit}"))):
        result = _vllsa(*bench, "--out", str(tmp_path / name), *extra)
        assert result.returncode == 0, result.stderr
        lifts[name] = json.loads((tmp_path / name / "episodes.jsonl").read_text().splitlines()[0])["lift"]
    assert lifts["fit"] != lifts["default"], lifts
    missing = _vllsa(*bench, "--out", str(tmp_path / "bad"), "--env-kwarg", f"plant_params={tmp_path / 'no.json'}")
    _one_line(missing, "does not exist")


def test_fit_writes_the_report_and_a_rerun_recording_of_logged_beside_simulated(short_log, tmp_path):
    from vllsa_gym.envs import rerun_log
    from vllsa_gym.sysid.deploy_log import SIGNALS
    from vllsa_gym.sysid.predict import load_run
    from vllsa_gym.sysid.recording import SOURCES, log_root

    out, rrd, report = tmp_path / "fit.json", tmp_path / "fit.rrd", tmp_path / "report"
    result = _run_cli(str(short_log), "--out", str(out), "--params", "knee_motor.k_t,knee.damping", "--rerun",
                      str(rrd), "--report", str(report), "--no-progress")
    assert result.returncode == 0, result.stderr
    assert "| `knee_motor.k_t` |" in (report / "report.md").read_text() and (report / "log0.png").stat().st_size
    summary = rerun_log.read_recording(rrd)
    assert {rerun_log.TIME_TIMELINE, rerun_log.TICK_TIMELINE} <= summary.timelines
    ticks = load_run(short_log).run.ticks
    for source in SOURCES:
        for name in SIGNALS:
            path = f"/{log_root(0)}/{source}/plots/{rerun_log.SERIES[name][0]}/{name}"
            assert summary.samples.get(path) == ticks, (path, summary.samples.get(path))


def test_parameters_the_log_does_not_determine_keep_their_defaults(short_log, tmp_path):
    out = tmp_path / "fit.json"  # 0.6 s: the hip off its torque-speed line, the slider never moves
    result = _run_cli(str(short_log), "--out", str(out), "--params", "hip_motor.R,slider.F_c0,slider.mu",
                      "--no-progress")
    assert result.returncode == 0, result.stderr
    for name, entry in json.loads(out.read_text())["parameters"].items():
        assert entry["interval"] is None and entry["value"] == entry["default"], (name, entry)
    assert "∞ (not determined: the default kept)" in result.stdout


# -- intervals ------------------------------------------------------------------------------------------

def test_repeated_and_uninformative_rows_count_once():
    from vllsa_gym.sysid.intervals import distinct_rows

    r = np.array([0.3, 0.3, 0.3, -0.1, 0.0])
    jac = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 0.5], [0.0, 0.0]])
    assert distinct_rows(r, jac).tolist() == [True, False, False, True, False]


def test_cluster_robust_intervals_cover_a_line_with_correlated_errors_and_flag_an_unseen_column():
    from vllsa_gym.sysid.intervals import robust_intervals

    rng = np.random.default_rng(0)
    groups = np.repeat(np.arange(40), 25)  # 40 windows of 25 rows sharing one offset each
    x = rng.uniform(-1.0, 1.0, groups.size)
    jac = np.column_stack([x, np.ones_like(x), np.zeros_like(x)])  # the third column moves no row
    covered, white_covered = 0, 0
    for _ in range(200):
        noise = rng.normal(0.0, 1.0, 40)[groups] + rng.normal(0.0, 0.1, groups.size)
        y = 2.0 * x + 1.0 + noise
        estimate = np.linalg.lstsq(jac[:, :2], y, rcond=None)[0]
        r = jac[:, :2] @ estimate - y
        half = robust_intervals(r, jac, groups, 0.95).half
        assert np.isinf(half[2]) and np.isfinite(half[:2]).all()
        covered += abs(estimate[1] - 1.0) <= half[1]
        white_covered += abs(estimate[1] - 1.0) <= robust_intervals(r, jac, np.arange(groups.size), 0.95).half[1]
    assert covered >= 0.9 * 200 and white_covered < 0.5 * 200, (covered, white_covered)


def test_columns_local_to_one_group_are_profiled_out_and_get_no_interval():
    from vllsa_gym.sysid.intervals import robust_intervals

    rng = np.random.default_rng(1)
    groups = np.repeat(np.arange(30), 20)  # a nuisance offset per group, like a window's rail velocity
    local = (groups[:, None] == np.arange(30)[None, :]).astype(float)
    covered = 0
    for _ in range(100):
        x = rng.uniform(-1.0, 1.0, groups.size)
        jac = np.column_stack([x, local])
        y = 2.0 * x + rng.normal(0.0, 1.0, 30)[groups] + rng.uniform(0.05, 0.5, 30)[groups] * \
            rng.normal(0.0, 1.0, groups.size)
        estimate = np.linalg.lstsq(jac, y, rcond=None)[0]
        found = robust_intervals(jac @ estimate - y, jac, groups, 0.95)
        half = found.half
        assert np.isfinite(half[0]) and np.isinf(half[1:]).all() and np.isnan(found.correlation[0, 1:]).all()
        covered += abs(estimate[0] - 2.0) <= half[0]
    assert covered >= 90, covered


# -- recovery of hidden parameters ------------------------------------------------------------------------

NOT_EXCITED = ("hip_motor.R",)
"""Hidden values the log cannot show: the hip never reaches its torque-speed line in a hop."""


@pytest.mark.slow
def test_fit_recovers_hidden_parameters_and_predicts_a_held_out_hop_better(tmp_path, deploy_log):
    from vllsa_gym.sysid.predict import load_run
    from vllsa_gym.sysid.report import rms_steps

    hidden = tmp_path / "hidden.json"  # the sim-leg reads it; the fitter only gets the log folders
    hidden.write_text(json.dumps({"parameters": HIDDEN}))
    fit_logs = [deploy_log(tmp_path / "fit0", str(hidden), max_time=FIT_LOG_TIME)]
    held_out = deploy_log(tmp_path / "held_out", str(hidden), max_time=2.0)
    out = tmp_path / "fit.json"
    result = _run_cli(*map(str, fit_logs), "--out", str(out), "--no-progress")
    assert result.returncode == 0, result.stderr
    fitted = json.loads(out.read_text())["parameters"]
    outside = {name: entry for name, entry in fitted.items() if name not in NOT_EXCITED and
               not (entry["interval"] is not None and abs(entry["value"] - HIDDEN[name]) <= entry["interval"])}
    assert not outside, outside
    assert all(fitted[name]["interval"] is None for name in NOT_EXCITED), fitted  # reported as not determined
    data = load_run(held_out)
    from vllsa_gym.sysid.fit import FitResult

    names = list(fitted)
    fit = FitResult(names, np.array([fitted[n]["default"] for n in names]),
                    np.array([fitted[n]["value"] for n in names]), np.zeros(len(names)), {}, {}, [])
    assert rms_steps(data, fit) < 0.2 * rms_steps(data, None)
