"""`vllsa reproduce`: the claims, the sensitivity table over model variants, --out/--report/--json."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from vllsa_gym.baselines.reproduction import BOOM_ONLY, NOT_VARIED, VARIANTS, Claim, sensitivity_table


def _claim(name: str, holds: bool) -> Claim:
    return Claim("V-A in-place", name, "paper", "sim", holds)


def test_sensitivity_table_marks_each_claim_per_variant_and_counts():
    default = [_claim("a", True), _claim("b", False)]
    variants = {"24 V bus": [_claim("a", False), _claim("b", False)],
                "flexion knee reading": [_claim("a", True), _claim("b", True)]}
    text = sensitivity_table(default, variants)
    assert "| claim | default | 24 V bus | flexion knee reading |" in text
    assert "| a | yes | no | yes |" in text and "| b | no | no | yes |" in text
    assert "| **claims holding** | **1** | **0** | **2** |" in text
    assert NOT_VARIED == () and "Not varied" not in text  # every variant the issue asks for is in the table


def test_slider_friction_beyond_70_mm_is_a_variant_both_ways():
    scales = {kwargs["slider"]["breakaway_scale_beyond"] for _, kwargs in VARIANTS if "slider" in kwargs}
    assert scales == {0.5, 1.5}


def test_variants_are_valid_env_keywords():
    import gymnasium as gym

    import vllsa_gym.envs  # noqa: F401

    for _, kwargs in VARIANTS:
        boom_only = set(kwargs) <= set(BOOM_ONLY)
        if not boom_only:
            gym.make("vllsa_gym/InPlaceHop-v0", **kwargs).close()
        gym.make("vllsa_gym/BoomHop-v0", **kwargs).close()
    assert any(set(kwargs) <= set(BOOM_ONLY) for _, kwargs in VARIANTS)  # the boom's mount is one


def test_reproduce_writes_report_and_json_where_asked_and_nothing_in_the_cwd(tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    out, report = tmp_path / "bench", tmp_path / "report" / "repro.md"
    json_path = tmp_path / "claims.json"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    cmd = [sys.executable, "-m", "vllsa_gym.cli", "reproduce", "--env", "vllsa_gym/InPlaceHop-v0", "--episodes", "1",
           "--out", str(out), "--report", str(report), "--json", str(json_path), "--no-progress"]
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert list(cwd.iterdir()) == []  # nothing written into the working folder
    text = report.read_text()
    assert "## Sensitivity" in text and "| **claims holding** |" in text
    data = json.loads(json_path.read_text())
    assert data["held"] == sum(c["holds"] for c in data["claims"]) and len(data["claims"]) == 8  # in-place only
    assert set(data["variants"]) == {label for label, _ in VARIANTS}
    assert data["variants"]["24 V bus"]["env_kwargs"] == {"joint_motor": {"V_bus": 24.0}}
    # each variant ran the bench in its own folder under --out
    # (a variant of the boom's alone runs nothing here: the in-place claims are the default's)
    in_place_variants = [kw for _, kw in VARIANTS if not set(kw) <= set(BOOM_ONLY)]
    assert (out / "episodes.jsonl").exists() and len(list(out.glob("variant*/episodes.jsonl"))) == len(in_place_variants)
    assert data["variants"]["knee leading on the boom"]["held"] == data["held"]
    # the default report path is inside --out
    done = subprocess.run([*cmd[:cmd.index("--report")], "--no-progress"], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0 and (out / "reproduction.md").exists() and list(cwd.iterdir()) == []


def test_obstacle_table_reports_the_highest_height_every_episode_cleared():
    from vllsa_gym.baselines.reproduction import highest_cleared, obstacle_table

    sweep = {0.06: {"dMD": 1.0, "cLS": 1.0, "cHS": 1.0, "VS": 0.0},
             0.12: {"dMD": 0.5, "cLS": 1.0, "cHS": 1.0, "VS": 0.0},
             0.24: {"dMD": 0.0, "cLS": 0.0, "cHS": 1.0, "VS": 0.0}}
    assert highest_cleared(sweep) == {"dMD": 0.06, "cLS": 0.12, "cHS": 0.24, "VS": None}
    text = obstacle_table(sweep)
    assert "| dMD | 100 % | 50 % | 0 % | 60 mm |" in text and "| VS | 0 % | 0 % | 0 % | none |" in text


def test_report_derives_the_slider_share_bound_and_the_boom_reach_from_the_summary():
    from vllsa_gym.baselines.reproduction import BOOM, IN_PLACE, MODES, why

    def row(hip, knee, slider, arc, hops, collided):
        groups = {g: {"hip": 1.0, "knee": 100.0} for g in ("jump", "retraction", "landing", "stance")}
        return {"lift_mean": 0.2, "hip_rise_mean": 0.3, "energy": {"hip": hip, "knee": knee, "slider": slider},
                "slider_share": slider / (hip + knee + slider), "peak_power": groups, "cleared": 0.0,
                "collided": collided, "arc_reached_mean": arc, "hops_mean": hops,
                "static_power": {"hip": 1.0, "knee": 4.0 if slider < 10 else 1.0}}

    boom = {m: row(40.0, 60.0, 2.0, 1.0, 3.0, 0.0) for m in MODES}
    boom["VS"] = row(30.0, 30.0, 30.0, 1.37, 2.0, 1.0)
    text = why({IN_PLACE: {m: row(5.0, 60.0, 2.0, 0.0, 1.0, 0.0) for m in MODES}, BOOM: boom})
    # 23.48 W × (0.20 + 0.28) s = 11.3 J a hop; 2.2 % needs 11.27·0.978/0.022 = 501 J a hop from the joint motors;
    # VS draws 60 J in 2 hops = 30 J a hop: the paper's figures need 501·2/60 = 16.7× that
    assert "= 11.3 J" in text and "at least 501 J per hop" in text and "30 J per landed hop" in text
    assert "16.7×" in text
    assert "cHS 4.00 W, VS 1.00 W (-75 %" in text  # the held stance's static power
    assert "VS 1.37 m in 2.0 hops, 100 % on the obstacle" in text and "dMD 1.00 m in 3.0 hops, 0 % on" in text
