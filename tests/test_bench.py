"""Baselines and ``vllsa bench``: stiffness commands per mode, JSON schema, orderings, bad input."""

import json
import subprocess
import sys
from dataclasses import asdict

import gymnasium as gym
import numpy as np
import pytest

import vllsa_gym.envs  # noqa: F401
from vllsa_gym.baselines.bench import (PHASE_GROUPS, PolicySpec, load_results, run_bench, slider_travel_in_hops,
                                       static_stance_power, summarize)
from vllsa_gym.baselines.modes import BASELINES, get_baseline
from vllsa_gym.phases import Phase

IN_PLACE = "vllsa_gym/InPlaceHop-v0"


def slider_commands(name, env_id=IN_PLACE, action_mode="binary"):
    """(phase, commanded slider target) of every tick of one episode of a baseline."""
    b = get_baseline(name)
    env = gym.make(env_id, record_ticks=True, action_mode=action_mode, **b.env_kwargs)
    policy = b.make_policy(env)
    obs, _ = env.reset(seed=0, options=b.reset_options or None)
    policy.reset()
    done = False
    while not done:
        obs, _, term, trunc, _ = env.step(policy.act(obs))
        done = term or trunc
    trace = env.unwrapped.rollout()
    return trace["phase"], trace["slider_target"], env.unwrapped.controller


@pytest.mark.slow
@pytest.mark.parametrize("action_mode", ["binary", "continuous"])
def test_constant_modes_hold_their_stiffness(action_mode):
    _, targets, ctl = slider_commands("cHS", action_mode=action_mode)
    assert np.all(targets == pytest.approx(ctl.x_high))
    _, targets, ctl = slider_commands("cLS", action_mode=action_mode)
    assert np.all(targets == pytest.approx(ctl.x_low))


def test_vs_is_low_only_around_retraction():
    phase, targets, ctl = slider_commands("VS")
    low = targets == ctl.x_low
    assert low.any() and (~low).any()
    # the schedule switches to low once per hop, at the first decision in RETRACTION
    starts = np.flatnonzero(np.diff(low.astype(int)) == 1) + 1
    assert len(starts) == 1 and phase[starts[0]] == Phase.RETRACTION
    assert np.all(targets[phase == Phase.LANDING] == ctl.x_high)


@pytest.mark.parametrize("env_id", [IN_PLACE, "vllsa_gym/BoomHop-v0"])
def test_the_bench_vs_and_the_robot_vs_are_one_schedule(env_id):
    """The bench's VS baseline and the robot runtime's VS policy command the same stiffness in every phase,
    the final stance included (the boom's lowers it, Fig. 7d): both read vllsa_gym.phases.vs_schedule."""
    from vllsa_gym.deploy.policies import VsPolicy
    from vllsa_gym.observation import OBS_SIZE, PHASE_OFFSET

    env = gym.make(env_id)
    gains = env.unwrapped.controller.gains
    bench, robot = get_baseline("VS").make_policy(env), VsPolicy(gains.name)
    high = env.unwrapped.actions.for_stiffness(True)
    for phase in Phase:
        obs = np.zeros(OBS_SIZE)
        obs[PHASE_OFFSET + int(phase)] = 1.0
        assert (bench.act(obs) == high) == bool(robot.act(obs)), phase
    stance = np.zeros(OBS_SIZE)
    stance[PHASE_OFFSET + int(Phase.STANCE)] = 1.0
    assert (bench.act(stance) == high) == gains.stance_high_stiffness


def test_static_stance_power_is_read_once_the_slider_is_at_its_setting():
    """The stance's static power averages the stance's last ticks with the slider at its commanded setting: the
    ticks before a VS stance's switch, the switch (the slider on its way) and every other phase are left out."""
    phase = np.array([Phase.LANDING] * 3 + [Phase.STANCE] * 7)
    target = np.array([0.098] * 4 + [0.038] * 6)  # the stance's first tick still at the landing's setting
    x = np.array([0.098] * 3 + [0.098, 0.098, 0.08, 0.05, 0.038, 0.03805, 0.038])
    trace = {"phase": phase.astype(int), "slider_x": x, "slider_target": target, "t": 1e-3 * np.arange(10),
             "power_knee": np.array([50.0, 40, 30, 20, 9, 8, 7, 1.0, 2.0, 3.0]), "power_hip": np.arange(10.0)}
    assert static_stance_power(trace, 1e-4) == {"hip": pytest.approx(8.0), "knee": pytest.approx(2.0)}
    # of a longer held run, the last `window` seconds: here the last 2 ms, its two ends' ticks counted
    assert static_stance_power(trace, 1e-4, window=0.002) == {"hip": pytest.approx(8.0), "knee": pytest.approx(2.0)}
    assert static_stance_power(trace, 1e-4, window=0.001) == {"hip": pytest.approx(8.5), "knee": pytest.approx(2.5)}
    trace["slider_x"][-1] = 0.039  # still moving at the stance's end: no static stance
    assert all(np.isnan(v) for v in static_stance_power(trace, 1e-4).values())
    trace["phase"][:] = int(Phase.LANDING)  # no stance
    assert all(np.isnan(v) for v in static_stance_power(trace, 1e-4).values())


def test_the_booms_vs_stance_lowers_the_stiffness_and_the_static_power(tmp_path):
    """On the boom VS's final stance commands low stiffness (Fig. 7d): the slider leaves the high setting in
    the held stance and the bench reads its static power after the switch, below cHS's."""
    specs = [PolicySpec(name, BASELINES[name].make_policy, BASELINES[name].env_kwargs) for name in ("cHS", "VS")]
    results = {r.policy: r for r in run_bench(["vllsa_gym/BoomHop-v0"], specs, 1, tmp_path, progress=False)}
    assert results["VS"].static_power["knee"] < results["cHS"].static_power["knee"]
    assert results["cHS"].slider_travel == 0.0


def test_a_long_hold_is_read_over_its_settled_last_second():
    """A 4 s hold's static power is its last second's (settled, docs/model.md), not the mean over the whole hold,
    which carries the landing's settling (in place cHS: 1.57 W over 4 s against 1.35 W settled)."""
    env = gym.make(IN_PLACE, record_ticks=True, phase_detector={"stance_hold": 4.0})
    policy = get_baseline("cHS").make_policy(env)
    obs, _ = env.reset(seed=0)
    term = trunc = False
    while not (term or trunc):
        obs, _, term, trunc, _ = env.step(policy.act(obs))
    trace = env.unwrapped.rollout()
    stance = np.flatnonzero(trace["phase"] == int(Phase.STANCE))
    static = static_stance_power(trace, env.unwrapped.loop.tolerance)["knee"]
    assert static == pytest.approx(trace["power_knee"][stance[-1001:]].mean())
    assert abs(static - trace["power_knee"][stance[-2001:-1000]].mean()) < 0.05 * static  # settled: 3rd s ≈ 4th s
    assert trace["power_knee"][stance[:1001]].mean() > 1.2 * static  # the first second is not


def test_slider_travel_is_the_hops_before_the_final_stance():
    phase = np.array([Phase.EXTENSION, Phase.RETRACTION, Phase.LANDING, Phase.STANCE, Phase.STANCE]).astype(int)
    trace = {"phase": phase, "slider_x": np.array([0.098, 0.090, 0.098, 0.06, 0.038])}
    assert slider_travel_in_hops(trace) == pytest.approx(0.008)  # the stance's 60 mm switch is not the hops'
    trace["phase"][:] = int(Phase.LANDING)
    assert slider_travel_in_hops(trace) == pytest.approx(0.060)  # no final stance: every tick


def test_dmd_runs_with_the_spring_disconnected():
    env = gym.make(IN_PLACE, **BASELINES["dMD"].env_kwargs)
    assert env.unwrapped.vllsa_connected is False


def test_unknown_baseline():
    with pytest.raises(ValueError, match=r"baseline 'XS' is not known; valid: \['dMD', 'cLS', 'cHS', 'VS', 'random'\]"):
        get_baseline("XS")


@pytest.fixture(scope="module")
def short_bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    specs = [PolicySpec(b.name, b.make_policy, b.env_kwargs, b.reset_options) for b in BASELINES.values()]
    results = run_bench([IN_PLACE], specs, episodes=2, out_dir=out, progress=False)
    return out, results


@pytest.mark.slow
def test_results_are_written_as_episodes_end_and_resume(short_bench):
    out, results = short_bench
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == len(results) == 2 * len(BASELINES)
    record = json.loads(lines[0])
    assert set(record) >= {"env_id", "policy", "seed", "lift", "peak_power", "energy", "slider_share"}
    assert set(record["peak_power"]) == set(PHASE_GROUPS)
    # a resumed run with one more episode only runs the missing ones
    specs = [PolicySpec("cHS", BASELINES["cHS"].make_policy)]
    more = run_bench([IN_PLACE], specs, episodes=3, out_dir=out, resume=True, progress=False)
    assert len(more) == len(results) + 1
    assert [r.seed for r in more if r.policy == "cHS"] == [0, 1, 2]


def test_energy_ordering_of_the_modes(short_bench):
    """With the same gains, the spring takes load off the knee motor: dMD > cLS > cHS in energy."""
    _, results = short_bench
    rows = summarize(results)[IN_PLACE]
    knee = {m: rows[m]["energy"]["knee"] for m in ("dMD", "cLS", "cHS")}
    assert knee["dMD"] > knee["cLS"] > knee["cHS"]
    assert all(rows[m]["lift_mean"] > 0.0 for m in rows)
    # a constant mode never moves the slider: it only pays the hold power, over settle + steps
    for r in results:
        if r.policy in ("dMD", "cHS"):
            duration = 0.3 + r.steps * 0.02
            assert r.energy["slider"] == pytest.approx(1.20 * duration, rel=0.03)


def test_resume_refuses_other_env_kwargs(tmp_path):
    """One folder never mixes two models: a resume with other --env-kwarg values is refused, from the API and
    from the CLI (one line, non-zero exit); the same values resume."""
    specs = [PolicySpec("cHS", BASELINES["cHS"].make_policy)]
    first = run_bench([IN_PLACE], specs, episodes=1, out_dir=tmp_path, progress=False, env_kwargs={"energy_weight": 0.01})
    with pytest.raises(ValueError, match=r"ran with env keyword arguments \{'energy_weight': 0.01\}, this run asks for \{\}"):
        run_bench([IN_PLACE], specs, episodes=2, out_dir=tmp_path, resume=True, progress=False)
    as_json = lambda results: [json.dumps(asdict(r)) for r in results]  # noqa: E731  (NaN fields: compare text)
    assert as_json(load_results(tmp_path / "episodes.jsonl")) == as_json(first)  # nothing run, nothing lost
    same = run_bench([IN_PLACE], specs, episodes=1, out_dir=tmp_path, resume=True, progress=False,
                     env_kwargs={"energy_weight": 0.01})
    assert as_json(same) == as_json(first)
    result = run_cli("bench", "--env", IN_PLACE, "--policy", "cHS", "--episodes", "2", "--out", str(tmp_path),
                     "--resume", "--no-progress", "--env-kwarg", "energy_weight=0.02")
    assert result.returncode != 0
    assert result.stderr.strip().count("\n") == 0 and "energy_weight': 0.02" in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_resume_refuses_a_folder_without_its_run_record(tmp_path):
    specs = [PolicySpec("cHS", BASELINES["cHS"].make_policy)]
    run_bench([IN_PLACE], specs, episodes=1, out_dir=tmp_path, progress=False)
    (tmp_path / "bench_run.json").unlink()
    with pytest.raises(ValueError, match="no bench_run.json"):
        run_bench([IN_PLACE], specs, episodes=2, out_dir=tmp_path, resume=True, progress=False)


def test_resume_refuses_a_refitted_plant_params_file(tmp_path):
    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps({"parameters": {"slider.mu": 0.02}}))
    specs = [PolicySpec("cHS", BASELINES["cHS"].make_policy)]
    kwargs = {"plant_params": str(fit)}
    run_bench([IN_PLACE], specs, episodes=1, out_dir=tmp_path / "out", progress=False, env_kwargs=kwargs)
    fit.write_text(json.dumps({"parameters": {"slider.mu": 0.03}}))
    with pytest.raises(ValueError, match="plant_params fit has changed"):
        run_bench([IN_PLACE], specs, episodes=2, out_dir=tmp_path / "out", resume=True, progress=False, env_kwargs=kwargs)


def test_corrupt_resume_file(tmp_path):
    (tmp_path / "episodes.jsonl").write_text('{"env_id": 1}\n')
    with pytest.raises(ValueError, match=r"episodes.jsonl:1 is not a bench episode record"):
        load_results(tmp_path / "episodes.jsonl")


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "vllsa_gym.cli", *args], capture_output=True, text=True)


@pytest.mark.slow
def test_cli_json_and_plots(tmp_path):
    result = run_cli("bench", "--env", IN_PLACE, "--policy", "cHS", "--policy", "VS", "--episodes", "1",
                     "--out", str(tmp_path), "--json", str(tmp_path / "b.json"), "--no-progress")
    assert result.returncode == 0, result.stderr
    assert "| cHS |" in result.stdout and "| VS |" in result.stdout
    data = json.loads((tmp_path / "b.json").read_text())
    assert set(data["summary"][IN_PLACE]) == {"cHS", "VS"}
    assert len(data["episodes"]) == 2
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["InPlaceHop-v0_energy.png", "InPlaceHop-v0_pareto.png",
                                                             "InPlaceHop-v0_peak_power.png"]
    assert "(no agent, or no VS, in this bench)" in (tmp_path / "pareto.md").read_text()
    assert data["pareto"] == {IN_PLACE: {}}


@pytest.mark.parametrize("args,message", [
    (["--env", "vllsa_gym/Nope-v0"], "unknown env id(s) ['vllsa_gym/Nope-v0']; valid:"),
    (["--policy", "XS"], "baseline 'XS' is not known"),
    (["--episodes", "0"], "--episodes 0 is not valid"),
])
@pytest.mark.slow
def test_cli_bad_input(tmp_path, args, message):
    result = run_cli("bench", "--out", str(tmp_path), "--no-progress", *args)
    assert result.returncode != 0
    assert message in result.stderr


@pytest.mark.slow
def test_zoo_agents_bench_from_their_export_without_sb3_or_pickles(tmp_path):
    """The default bench never unpickles: SB3, torch and pickle.load are out of reach, the zoo still runs."""
    code = ("import sys, pickle\n"
            "for name in ('stable_baselines3', 'torch'): sys.modules[name] = None\n"
            "def refuse(*args, **kwargs): raise AssertionError('unpickled a file')\n"
            "pickle.load = pickle.loads = refuse\n"
            "from vllsa_gym.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n")
    from vllsa_gym.agents import runs as rf

    agent = next((r.name for r in rf.zoo_runs() if rf.run_info(r)["env_id"] == IN_PLACE), None)
    if agent is None:
        pytest.skip("no in-place agent in agents/zoo/")
    bench = [sys.executable, "-c", code, "bench", "--env", IN_PLACE, "--policy", agent,
             "--episodes", "1", "--no-progress"]
    result = subprocess.run([*bench, "--out", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert f"| {agent} |" in result.stdout
    pickled = subprocess.run([*bench, "--out", str(tmp_path / "p"), "--pickles"], capture_output=True, text=True)
    assert pickled.returncode != 0 and "--pickles needs stable-baselines3" in pickled.stderr


def _row(lift, energy, cleared=None):
    row = {"lift_mean": lift, "energy": {"hip": 1.0, "knee": energy - 3.0, "slider": 2.0}}
    if cleared is not None:
        row["cleared"] = cleared
    return row


PARETO_SUMMARY = {IN_PLACE: {
    "dMD": _row(0.14, 156.0), "cLS": _row(0.15, 126.0), "cHS": _row(0.15, 102.0), "VS": _row(0.10, 96.0),
    "random": _row(0.20, 120.0),
    # two seeds above and left of VS on average (one seed alone is not), three seeds below it
    "ppo-a-s0": _row(0.12, 80.0), "ppo-a-s1": _row(0.10, 100.0),
    "ppo-b-s0": _row(0.05, 60.0), "ppo-b-s1": _row(0.06, 62.0), "ppo-b-s2": _row(0.07, 64.0),
}}


def test_pareto_points_group_the_seeds_of_an_agent_and_mark_their_mean():
    from vllsa_gym.baselines.bench import pareto_points, pareto_verdicts

    points = pareto_points(PARETO_SUMMARY[IN_PLACE])
    assert [(p.label, p.kind) for p in points if p.kind == "baseline"] == [
        ("dMD", "baseline"), ("cLS", "baseline"), ("cHS", "baseline"), ("VS", "baseline"), ("random", "baseline")]
    seeds = [p for p in points if p.kind == "seed"]
    assert [(p.group, p.energy, p.lift) for p in seeds][:2] == [("ppo-a", 80.0, 0.12), ("ppo-a", 100.0, 0.10)]
    means = {p.group: p for p in points if p.kind == "mean"}
    assert means["ppo-a"].energy == pytest.approx(90.0) and means["ppo-a"].lift == pytest.approx(0.11)
    assert means["ppo-b"].label == "ppo-b (3 seeds)" and means["ppo-b"].lift == pytest.approx(0.06)
    verdicts = pareto_verdicts(PARETO_SUMMARY)[IN_PLACE]
    assert verdicts["ppo-a"]["above_left_of_vs"] and not verdicts["ppo-b"]["above_left_of_vs"]
    assert verdicts["ppo-a"]["vs_lift"] == 0.10 and verdicts["ppo-a"]["vs_energy"] == 96.0


def test_pareto_markdown_says_per_agent_whether_it_beats_vs():
    from vllsa_gym.baselines.bench import pareto_markdown, pareto_verdicts

    lines = pareto_markdown(pareto_verdicts(PARETO_SUMMARY)).splitlines()
    assert lines == [
        "- InPlaceHop-v0, ppo-a (2 seeds): above and left of VS: lift 0.110 m (+10 %), energy 90.0 J (-6 %) "
        "against VS's 0.100 m, 96.0 J",
        "- InPlaceHop-v0, ppo-b (3 seeds): not above and left of VS: lift 0.060 m (-40 %), energy 62.0 J (-35 %) "
        "against VS's 0.100 m, 96.0 J",
    ]


def _pixels_of(image, color, tol=0.04) -> int:
    return int((np.abs(image[..., :3] - np.asarray(color)).max(axis=-1) < tol).sum())


def test_pareto_png_reads_back_with_each_agent_in_its_colour(tmp_path):
    import matplotlib.colors
    import matplotlib.image

    from vllsa_gym.baselines.bench import write_pareto

    summary = {**PARETO_SUMMARY, "vllsa_gym/BoomHop-v0": {"VS": _row(0.01, 375.0, 0.0), "cHS": _row(0.09, 245.0, 0.0),
                                                          "ppo-c-s0": _row(0.08, 240.0, 0.2)}}
    paths = write_pareto(summary, tmp_path)
    assert [p.name for p in paths] == ["InPlaceHop-v0_pareto.png", "BoomHop-v0_pareto.png"]
    inplace = matplotlib.image.imread(paths[0])
    assert inplace.shape[0] > 400 and inplace.shape[1] > 600
    c0, c1, c2 = (matplotlib.colors.to_rgb(f"C{k}") for k in range(3))
    assert _pixels_of(inplace, c0) > 50 and _pixels_of(inplace, c1) > 50  # ppo-a and ppo-b
    assert _pixels_of(inplace, c2) == 0  # no third agent
    boom = matplotlib.image.imread(paths[1])
    assert _pixels_of(boom, c0) > 50 and _pixels_of(boom, c1) == 0


def test_boom_episodes_record_how_far_the_hip_got_and_whether_it_hit_the_obstacle(tmp_path):
    """The boom's row says how far each mode's hip got along the arc, in how many hops, and how often it ended on
    the obstacle: what the reproduction report's boom paragraph is written from."""
    specs = [PolicySpec("cHS", BASELINES["cHS"].make_policy, BASELINES["cHS"].env_kwargs)]
    results = run_bench(["vllsa_gym/BoomHop-v0"], specs, episodes=1, out_dir=tmp_path, progress=False)
    (r,) = results
    assert r.collided in (True, False) and 0.2 < r.arc_reached < 3.0
    row = summarize(load_results(tmp_path / "episodes.jsonl"))["vllsa_gym/BoomHop-v0"]["cHS"]
    assert row["collided"] == float(r.collided) and row["arc_reached_mean"] == pytest.approx(r.arc_reached)
    assert row["hops_mean"] == len(r.hop_lifts)
    # in place there is neither
    specs = [PolicySpec("cHS", BASELINES["cHS"].make_policy, BASELINES["cHS"].env_kwargs)]
    (inplace,) = run_bench([IN_PLACE], specs, episodes=1, out_dir=tmp_path / "in_place", progress=False)
    assert inplace.collided is None and np.isnan(inplace.arc_reached)
