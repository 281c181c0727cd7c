"""Per-hop measurements of the boom's forward gait (docs/model.md, "Forward gait (boom)"); changes nothing.

For each baseline mode (seed 0, the Python reference tick, which the C kernel equals bit for bit) it runs one
``vllsa_gym/BoomHop-v0`` episode and prints a Markdown table, one row per flight: the hip's arc at lift-off
(RETRACTION entered) and at the next touchdown (LANDING entered) [m], the gait's v̂, v* [m/s] and placement
d_place [m] planned at the lift-off, the measured take-off rise v_z = ḣ [m/s], the hip's apex height [m], the
knee's and the foot's distance to the obstacle's near face at lift-off and at touchdown [m] (negative: before
it; measured along the obstacle box's axis, as ``LegPlant.beyond_obstacle`` does), and the first thing to
touch the obstacle (geom, phase, arc).  With ``--seeds`` it prints the table of the first seed and, per
mode, a line over all of them: the episodes that clear the obstacle, the hops, the first contacts.

    python scripts/boom_hops.py [--modes dMD cLS cHS VS] [--gait none] [--seeds 0 1 2 3 4]
                                [--knee-side leading] [--first-speed 0.5]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import mujoco
import numpy as np

import vllsa_gym.envs  # noqa: F401  (registers the ids)
from vllsa_gym.baselines.modes import BASELINES
from vllsa_gym.forward_gait import KNEE_SIDES, STATE_FIELDS
from vllsa_gym.phases import Phase

BOOM = "vllsa_gym/BoomHop-v0"
SEED = 0
"""The seed of docs/model.md's measured tables."""


def _near_face_distance(plant, site: int) -> tuple[float, float]:
    """(distance past the obstacle's near face along its axis [m], height [m]) of a site's position."""
    d, g = plant.data, plant.idx.obstacle_geom
    centre, axis = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)[:, 0]
    half_depth = float(plant.model.geom_size[g, 0])
    p = d.site_xpos[site]
    return float((p - centre) @ axis + half_depth), float(p[2])


def run_mode(mode: str, gait: str | None = "forward", seed: int = SEED, first_speed: float | None = None,
             **env_kwargs) -> tuple[list[dict], dict | None, dict]:
    """One episode of ``mode``: its flights (see the module docstring), its first obstacle contact, its info."""
    b = BASELINES[mode]
    env = gym.make(BOOM, native_tick=False, gait=gait, **b.env_kwargs, **env_kwargs)
    u = env.unwrapped
    if first_speed is not None:
        u.loop.gait.first_speed = first_speed
    policy = b.make_policy(env)
    obs, info = env.reset(seed=seed, options=b.reset_options)
    plant, tick_once = u.plant, u._tick
    flights: list[dict] = []
    contact: list[dict] = []
    last = [int(u.controller.phase)]

    def tick():
        landed = tick_once()
        phase = int(u.controller.phase)
        arc = u._arc() - u.arc_start
        knee = _near_face_distance(plant, plant.idx.knee_site)
        foot = _near_face_distance(plant, plant.idx.foot_site)
        hip_z = plant.hip_height()
        if phase != last[0] and phase == Phase.RETRACTION:
            row = dict(lo_arc=arc, knee_lo=knee[0], foot_lo=foot[0], apex=hip_z)
            if u.loop.gait is not None:
                st = dict(zip(STATE_FIELDS, u.loop.gait.state.tolist()))
                row.update(v_hat=st["v_hat"], v_star=st["v_star"], d_place=st["d_place"], vz=st["vz"])
            flights.append(row)
        elif phase != last[0] and phase == Phase.LANDING and flights and "td_arc" not in flights[-1]:
            flights[-1].update(td_arc=arc, knee_td=knee[0], foot_td=foot[0])
        if flights and "td_arc" not in flights[-1]:
            flights[-1]["apex"] = max(flights[-1]["apex"], hip_z)
        if not contact:
            m, d, g = plant.model, plant.data, plant.idx.obstacle_geom
            for k in range(d.ncon):
                c = d.contact[k]
                if g in (c.geom1, c.geom2):
                    other = c.geom2 if c.geom1 == g else c.geom1
                    contact.append(dict(geom=mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, other),
                                        phase=Phase(phase).name, arc=arc, hop=len(flights)))
                    break
        last[0] = phase
        return landed

    u._tick = tick
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        done = terminated or truncated
    return flights, (contact[0] if contact else None), info


def _fmt(value) -> str:
    return "-" if value is None else (f"{value:+.3f}" if isinstance(value, float) else str(value))


def table(mode: str, flights: list[dict], contact: dict | None, info: dict) -> str:
    """The Markdown table of one mode's flights and its end."""
    cols = ("lo_arc", "td_arc", "v_hat", "v_star", "d_place", "vz", "apex", "knee_lo", "foot_lo", "knee_td", "foot_td")
    lines = [f"### {mode}", "", "| hop | " + " | ".join(cols) + " |", "|" + " --- |" * (len(cols) + 1)]
    for k, f in enumerate(flights, 1):
        lines.append(f"| {k} | " + " | ".join(_fmt(f.get(c)) for c in cols) + " |")
    end = "no contact" if contact is None else (
        f"{contact['geom']} touches it in hop {contact['hop']} ({contact['phase']}) at {contact['arc']:.3f} m")
    lines += ["", f"{end}; cleared: {info['obstacle_cleared']}; final arc {info['arc']:.3f} m", ""]
    return "\n".join(lines)


def summary(mode: str, runs: list[tuple[list[dict], dict | None, dict]]) -> str:
    """One line over seeds: episodes that clear, hops flown, first contacts (geom, phase)."""
    cleared = sum(bool(info["obstacle_cleared"]) for *_, info in runs)
    hops = [len(flights) for flights, *_ in runs]
    contacts = ["none" if c is None else f"{c['geom']} {c['phase']}" for _, c, _ in runs]
    return f"| {mode} | {cleared}/{len(runs)} | {hops} | {', '.join(contacts)} |"


def _positive(text: str) -> float:
    value = float(text)
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not valid; valid: a number > 0 [m/s]")
    return value


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", nargs="+", default=["dMD", "cLS", "cHS", "VS"], choices=sorted(BASELINES),
                        metavar="MODE", help=f"baseline modes (default: dMD cLS cHS VS; valid: {sorted(BASELINES)})")
    parser.add_argument("--gait", default="forward", choices=("forward", "none"),
                        help="'forward' (default) or 'none' (Fig. 7 alone)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[SEED], help="episode seeds (default: 0)")
    parser.add_argument("--knee-side", choices=KNEE_SIDES, default=None, help="the boom's mount (default: trailing)")
    parser.add_argument("--first-speed", type=_positive, default=None,
                        help="the gait's first push speed [m/s] (default: forward_gait.FIRST_SPEED)")
    args = parser.parse_args(argv)
    gait = None if args.gait == "none" else args.gait
    kwargs = {} if args.knee_side is None else {"knee_side": args.knee_side}
    lines = ["| mode | cleared | hops | first contact |", "| --- | --- | --- | --- |"]
    for mode in args.modes:
        runs = [run_mode(mode, gait, seed, args.first_speed, **kwargs) for seed in args.seeds]
        print(table(mode, *runs[0]))
        lines.append(summary(mode, runs))
    if len(args.seeds) > 1:
        print(f"Seeds {args.seeds}:\n\n" + "\n".join(lines))


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
