"""The VLLSA paper's hopping claims (Sec. V) beside the simulated values, for ``docs/reproduction.md``.

Each claim is a :class:`Claim`: the paper's statement, the paper's figure, the
simulated figure computed from a bench summary, and whether the simulation
agrees.  Nothing here is tuned: the bench runs every mode with the same gains.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

from vllsa_gym.baselines.bench import percent_change
from vllsa_gym.hop_controller import hs_ls_switch_time, stiffness_positions
from vllsa_gym.paper_data import P0_NO_LOAD, SWITCH_STROKE, SWITCH_TIME
from vllsa_gym.params import JointMotorParams, RobotParams
from vllsa_gym.phases import PhaseDetectorParams
from vllsa_gym.vmc import BOOM_GAINS

IN_PLACE = "vllsa_gym/InPlaceHop-v0"
BOOM = "vllsa_gym/BoomHop-v0"
MODES = ("dMD", "cLS", "cHS", "VS")


@dataclass(frozen=True)
class Claim:
    """One statement of the paper against the simulation."""

    section: str
    statement: str
    paper: str
    simulated: str
    holds: bool


def _ordered(values: dict[str, float], order: tuple[str, ...]) -> bool:
    return all(values[a] > values[b] for a, b in zip(order, order[1:]))


def _fmt_order(values: dict[str, float], unit: str) -> str:
    return ", ".join(f"{k} {v:.3g} {unit}" for k, v in sorted(values.items(), key=lambda kv: -kv[1]))


def in_place_claims(rows: dict) -> list[Claim]:
    """Claims of Sec. V-A from the in-place summary rows (one per mode)."""
    lift = {m: rows[m]["lift_mean"] for m in MODES}
    energy = {m: sum(rows[m]["energy"].values()) for m in MODES}
    retract = {m: rows[m]["peak_power"]["retraction"]["knee"] for m in MODES}
    landing = {m: rows[m]["peak_power"]["landing"]["knee"] for m in MODES}
    vs_dmd = percent_change(lift["VS"], lift["dMD"])
    vs_chs = percent_change(lift["VS"], lift["cHS"])
    cls_share = 100 * landing["cLS"] / landing["dMD"] if landing["dMD"] else float("nan")
    sec = "V-A in-place"
    return [
        Claim(sec, "VS jumps highest of the four modes", "VS highest", _fmt_order(lift, "m"),
              max(lift, key=lift.get) == "VS"),
        Claim(sec, "VS foot lift over dMD", "+37.8 %", f"{vs_dmd:+.1f} %", abs(vs_dmd - 37.8) <= 10),
        Claim(sec, "VS foot lift over cHS", "+17.4 %", f"{vs_chs:+.1f} %", abs(vs_chs - 17.4) <= 10),
        Claim(sec, "heights order VS > cHS > cLS > dMD", "VS > cHS > cLS > dMD", _fmt_order(lift, "m"),
              _ordered(lift, ("VS", "cHS", "cLS", "dMD"))),
        Claim(sec, "energy order dMD > cLS > cHS > VS", "dMD > cLS > cHS > VS", _fmt_order(energy, "J"),
              _ordered(energy, ("dMD", "cLS", "cHS", "VS"))),
        Claim(sec, "knee peak power at retraction lowest in VS", "VS lowest", _fmt_order(retract, "W"),
              min(retract, key=retract.get) == "VS"),
        Claim(sec, "knee peak power at landing highest in dMD", "dMD highest", _fmt_order(landing, "W"),
              max(landing, key=landing.get) == "dMD"),
        Claim(sec, "cLS landing peak power relative to dMD", "≈ 80 %", f"{cls_share:.0f} %", abs(cls_share - 80) <= 10),
    ]


def boom_claims(rows: dict) -> list[Claim]:
    """Claims of Sec. V-B from the boom summary rows."""
    cleared = {m: rows[m].get("cleared", 0.0) for m in MODES}
    retraction = percent_change(rows["VS"]["peak_power"]["retraction"]["knee"],
                                rows["cHS"]["peak_power"]["retraction"]["knee"])
    stance = percent_change(rows["VS"]["static_power"]["knee"], rows["cHS"]["static_power"]["knee"])
    knee_energy = percent_change(rows["VS"]["energy"]["knee"], rows["cHS"]["energy"]["knee"])
    share = 100 * rows["VS"]["slider_share"]
    sec = "V-B forward"
    return [
        Claim(sec, "dMD and cLS do not clear the 0.24 m obstacle", "neither clears",
              f"dMD {100 * cleared['dMD']:.0f} %, cLS {100 * cleared['cLS']:.0f} % of episodes clear",
              cleared["dMD"] == 0 and cleared["cLS"] == 0),
        Claim(sec, "cHS and VS clear it", "both clear",
              f"cHS {100 * cleared['cHS']:.0f} %, VS {100 * cleared['VS']:.0f} % of episodes clear",
              cleared["cHS"] == 1 and cleared["VS"] == 1),
        Claim(sec, "VS vs cHS knee peak power at retraction", "≈ −50 %", f"{retraction:+.0f} %",
              abs(retraction + 50) <= 15),
        Claim(sec, "VS vs cHS knee static power in stance", "≈ −68 %", f"{stance:+.0f} %", abs(stance + 68) <= 15),
        Claim(sec, "VS vs cHS knee energy", "−42.8 %", f"{knee_energy:+.1f} %", abs(knee_energy + 42.8) <= 10),
        Claim(sec, "stiffness motor share of all energy (VS)", "2.2 %", f"{share:.1f} %", abs(share - 2.2) <= 1.0),
    ]


def claims(summary: dict) -> list[Claim]:
    """Every claim the summary has the envs and modes for."""
    out = []
    if IN_PLACE in summary and all(m in summary[IN_PLACE] for m in MODES):
        out += in_place_claims(summary[IN_PLACE])
    if BOOM in summary and all(m in summary[BOOM] for m in MODES):
        out += boom_claims(summary[BOOM])
    return out


VARIANTS: tuple[tuple[str, dict], ...] = (
    ("24 V bus", {"joint_motor": {"V_bus": 24.0}}),
    ("ω_nl −25 %", {"joint_motor": {"omega_nl": 0.75 * JointMotorParams().omega_nl}}),
    ("ω_nl +25 %", {"joint_motor": {"omega_nl": 1.25 * JointMotorParams().omega_nl}}),
    ("flexion knee reading", {"knee_reading": "flexion"}),
    ("retraction bound −25 %", {"phase_detector": {"retraction_scale": 0.75}}),
    ("retraction bound +25 %", {"phase_detector": {"retraction_scale": 1.25}}),
    ("slider friction beyond 70 mm −50 %", {"slider": {"breakaway_scale_beyond": 0.5}}),
    ("slider friction beyond 70 mm +50 %", {"slider": {"breakaway_scale_beyond": 1.5}}),
    ("joints-only touchdown", {"phase_detector": {"touchdown": "joints"}}),
    ("knee leading on the boom", {"knee_side": "leading"}),
    ("slider wait past the apex", {"phase_detector": {"until_apex": False}}),
    ("stance held 0.5 s", {"phase_detector": {"stance_hold": 0.5}}),
    ("stance held 2 s", {"phase_detector": {"stance_hold": 2.0}}),
    ("stance held 4 s", {"phase_detector": {"stance_hold": 4.0}}),  # settled: docs/model.md, "How static the held stance is"
)
"""The model variants of the sensitivity table: (label, env keyword arguments); the default model is the 48 V
bus, the datasheet's ω_nl, the offset knee reading, the retraction bound derived from the slider model, the
measured breakaway law extrapolated beyond 70 mm, touchdown from the motor current, the leg clamped to the
boom with its knee trailing and the stance after the hops held 1 s."""
BOOM_ONLY = ("knee_side",)
"""Keyword arguments only the boom takes: a variant of them runs the boom alone and keeps the default's in-place
episodes (it cannot change them)."""
NOT_VARIED: tuple[str, ...] = ()
"""Variants the issue asks for that the model cannot express yet (none)."""


OBSTACLE_SWEEP = (0.06, 0.12, 0.18, 0.24, 0.30)
"""Obstacle heights [m] of the boom sweep (the paper's is 0.24 m)."""


def boom_switch_travel(params: RobotParams | None = None) -> float:
    """The slider's travel [m] between the boom's high and low settings (65 and 11 N·m/rad, Fig. 7 caption)."""
    x_low, x_high = stiffness_positions(BOOM_GAINS, params or RobotParams())
    return abs(x_high - x_low)


def reproduce(run: Callable[..., dict], episodes: int, command: str) -> tuple[str, dict]:
    """The report (Markdown) and its JSON: the claims on the default model, under each of :data:`VARIANTS`, and
    the boom's obstacle sweep.

    ``run(env_kwargs, name, env_ids=None)`` runs the bench of the four modes with those extra env keyword
    arguments (``name`` a folder-safe label; ``env_ids`` None for every env) and returns its summary.
    """
    summary = run({}, "default")
    default = claims(summary)
    variants = {}
    for k, (label, kwargs) in enumerate(VARIANTS):
        if set(kwargs) <= set(BOOM_ONLY):  # the boom's alone; without the boom, the default's claims
            rows = run(kwargs, f"variant{k}_{_slug(label)}", (BOOM,)) if BOOM in summary else {}
            variants[label] = claims({**summary, **rows})
        else:
            variants[label] = claims(run(kwargs, f"variant{k}_{_slug(label)}"))
    sweep = {}
    if BOOM in summary:
        for height in OBSTACLE_SWEEP:
            rows = run({"obstacle_height": height}, f"obstacle_{round(1000 * height)}mm", (BOOM,))[BOOM]
            sweep[height] = {m: rows[m].get("cleared", 0.0) for m in MODES}
    text = report(summary, command, episodes) + "\n" + sensitivity_table(default, variants) + "\n"
    if sweep:
        text += "\n" + obstacle_table(sweep) + "\n"
    data = {
        "command": command,
        "episodes": episodes,
        "held": sum(c.holds for c in default),
        "claims": [asdict(c) for c in default],
        "variants": {label: {"env_kwargs": dict(VARIANTS)[label], "held": sum(c.holds for c in rows),
                             "claims": [asdict(c) for c in rows]} for label, rows in variants.items()},
        "not_varied": list(NOT_VARIED),
        "obstacle_sweep": {"heights": list(sweep), "cleared": {str(h): v for h, v in sweep.items()},
                           "highest_cleared": highest_cleared(sweep)},
        "summary": summary,
    }
    return text, data


def _slug(label: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in label.encode("ascii", "ignore").decode()).strip("_")


def sensitivity_table(default: list[Claim], variants: dict[str, list[Claim]]) -> str:
    """Markdown: per claim, whether it holds on the default model and under each variant."""
    labels = list(variants)
    lines = ["## Sensitivity", "",
             "Whether each claim holds on the default model (48 V bus, datasheet ω_nl, knee reading θ_K = flexion"
             " − 27.27°, retraction bound derived from the slider model, the slider's breakaway law extrapolated"
             " beyond 70 mm, touchdown from the motor current, the knee trailing on the boom, the stance after the"
             " hops held 1 s) and with one choice changed at a time (all modes alike).", "",
             "| claim | default | " + " | ".join(labels) + " |",
             "| --- | --- | " + " | ".join("---" for _ in labels) + " |"]
    mark = {True: "yes", False: "no"}
    for k, claim in enumerate(default):
        cells = [mark[variants[label][k].holds] if k < len(variants[label]) else "–" for label in labels]
        lines.append(f"| {claim.statement} | {mark[claim.holds]} | " + " | ".join(cells) + " |")
    lines.append("| **claims holding** | **" + str(sum(c.holds for c in default)) + "** | "
                 + " | ".join(f"**{sum(c.holds for c in variants[label])}**" for label in labels) + " |")
    if NOT_VARIED:
        lines += ["", "Not varied: " + "; ".join(NOT_VARIED) + "."]
    return "\n".join(lines) + "\n"


def highest_cleared(sweep: dict[float, dict[str, float]]) -> dict[str, float | None]:
    """Per mode the tallest swept obstacle [m] every episode cleared (None: not even the lowest)."""
    return {m: max((h for h, row in sweep.items() if row[m] >= 1.0), default=None) for m in MODES}


def obstacle_table(sweep: dict[float, dict[str, float]]) -> str:
    """Markdown: the boom's obstacle sweep, the share of episodes clearing each height, and the tallest cleared."""
    heights = sorted(sweep)
    best = highest_cleared(sweep)
    lines = ["## Obstacle sweep (boom)", "",
             "Share of episodes that pass each obstacle height without touching it (the paper's is 0.24 m; cHS and VS"
             " clear it there, dMD and cLS do not), and the tallest height every episode cleared.", "",
             "| mode | " + " | ".join(f"{1000 * h:.0f} mm" for h in heights) + " | highest cleared |",
             "| --- | " + " | ".join("---" for _ in heights) + " | --- |"]
    for m in MODES:
        top = "none" if best[m] is None else f"{1000 * best[m]:.0f} mm"
        lines.append(f"| {m} | " + " | ".join(f"{100 * sweep[h][m]:.0f} %" for h in heights) + f" | {top} |")
    return "\n".join(lines) + "\n"


def report(summary: dict, command: str, episodes: int) -> str:
    """``docs/reproduction.md`` (leg part) as Markdown."""
    rows = claims(summary)
    held = sum(c.holds for c in rows)
    lines = [
        "# Reproduction of the VLLSA paper's hopping results",
        "",
        f"Generated by `{command}` ({episodes} episodes per mode and env, seeds 0..{episodes - 1}).",
        "Every mode runs the same VMC gains and initial state (Fig. 6/7 captions); nothing is tuned per mode.",
        "",
        f"{held} of {len(rows)} claims hold in simulation.",
        "",
        "| section | claim | paper | simulated | holds |",
        "| --- | --- | --- | --- | --- |",
    ]
    lines += [f"| {c.section} | {c.statement} | {c.paper} | {c.simulated} | {'yes' if c.holds else 'no'} |"
              for c in rows]
    lines += ["", why(summary)]
    return "\n".join(lines) + "\n"


def why(summary: dict) -> str:
    """The measured reasons behind the claims that do not hold (Markdown), from the summary's own numbers."""
    out = ["## Why some claims do not hold", "",
           "Power and energy are the drives' electrical power P_el = V_bus·I_bus = R·I² + τ·ω (copper loss plus"
           " mechanical power, no regeneration), the quantity the paper's current-based plots show"
           " (`docs/model.md`, \"Joint motors\")."]
    if IN_PLACE in summary and all(m in summary[IN_PLACE] for m in MODES):
        rows = summary[IN_PLACE]
        rise = ", ".join(f"{m} {rows[m]['hip_rise_mean']:.3f} m" for m in MODES)
        slider = {m: rows[m]["energy"]["slider"] for m in MODES}
        total = {m: sum(rows[m]["energy"].values()) for m in MODES}
        retract = {m: rows[m]["peak_power"]["retraction"]["knee"] for m in MODES}
        out += ["",
                f"* **In place** the hip rises {rise}. The modes differ in the push-off, where the knee motor meets"
                " its torque–speed envelope and the spring's torque adds to the jump, and in the tuck, which the"
                " VS leg starts later in its flight, after waiting at h_e for its HS→LS switch (VS's foot"
                f" lift {percent_change(rows['VS']['lift_mean'], rows['dMD']['lift_mean']):+.1f} % over dMD,"
                f" {percent_change(rows['VS']['lift_mean'], rows['cHS']['lift_mean']):+.1f} % over cHS; the paper:"
                " +37.8 %, +17.4 %). The constant modes' tuck, at the knee's speed limit, is over in about 65 ms, so"
                " their foot peaks early in the climb; VS's comes at its apex (the timings in `docs/model.md`,"
                " \"What the paper's controller does in this model\").",
                f"* **Energy order.** VS's slider switches twice a hop (HS→LS in the air, back in stance) and draws"
                f" {slider['VS']:.1f} J against {slider['cHS']:.1f} J for a constant mode"
                f" ({100 * rows['VS']['slider_share']:.1f} % of VS's energy; the paper: 2.2 %), which puts VS's total"
                f" ({total['VS']:.1f} J) above cHS's ({total['cHS']:.1f} J). The calibrated slider breaks away"
                " against the roller preload (`docs/model.md`, \"Slider drive\").",
                f"* **Retraction peak power.** The VS leg now waits for the HS→LS switch and then tucks as the others"
                f" do; every mode's knee peaks where the motor saturates in the tuck (VS {retract['VS']:.0f} W, cHS"
                f" {retract['cHS']:.0f} W): the spring is nearly unloaded (q ≈ 6°) when the tuck starts, so a softer"
                " spring saves little peak power."]
    if BOOM in summary and all(m in summary[BOOM] for m in MODES):
        rows = summary[BOOM]
        cleared = ", ".join(f"{m} {100 * rows[m].get('cleared', 0.0):.0f} %" for m in MODES)
        static = {m: rows[m]["static_power"]["knee"] for m in ("cHS", "VS")}
        hold = PhaseDetectorParams().stance_hold
        stance_change = percent_change(static["VS"], static["cHS"])
        switch = hs_ls_switch_time(BOOM_GAINS, RobotParams())
        travel = boom_switch_travel()
        # the paper's own switching speed over its measured stroke (Fig. 4c, q <= 12 deg), both directions
        at_paper_speed = [travel / SWITCH_STROKE * SWITCH_TIME[(way, "small")] for way in ("LS->HS", "HS->LS")]
        knee_energy = percent_change(rows["VS"]["energy"]["knee"], rows["cHS"]["energy"]["knee"])
        vs_retract = percent_change(rows["VS"]["peak_power"]["retraction"]["knee"],
                                    rows["cHS"]["peak_power"]["retraction"]["knee"])
        reach = "; ".join(f"{m} {rows[m].get('arc_reached_mean', float('nan')):.2f} m in"
                          f" {rows[m].get('hops_mean', float('nan')):.1f} hops,"
                          f" {100 * rows[m].get('collided', 0.0):.0f} % on the obstacle" for m in MODES)
        others = {m: rows[m]["energy"]["hip"] + rows[m]["energy"]["knee"] for m in MODES}
        cycle = P0_NO_LOAD * (SWITCH_TIME[("LS->HS", "small")] + SWITCH_TIME[("HS->LS", "small")])
        hops_vs = max(rows["VS"].get("hops_mean", 1.0), 1.0)
        needed = cycle * (1 - 0.022) / 0.022  # joint-motor energy per hop for a 2.2 % slider share [J]
        out += ["",
                f"* **The boom** (cleared: {cleared}). The forward gait places the foot and plans the hops the same"
                f" way for every mode (`docs/model.md`, \"Forward gait (boom)\"); the hip's farthest arc, the hops"
                f" and the episodes that end on the obstacle: {reach}. The VS leg's 65 → 11 N·m/rad switch takes"
                f" {switch:.2f} s in the slider model at h_e (the slider at 98 mm, beyond the paper's measured"
                " 35-70 mm), longer than a flight; even at the paper's own measured speed (35 mm in"
                f" {SWITCH_TIME[('LS->HS', 'small')]:.2f}-{SWITCH_TIME[('HS->LS', 'small')]:.2f} s, Fig. 4c) its"
                f" {1000 * travel:.1f} mm of travel would take {at_paper_speed[0]:.2f}-{at_paper_speed[1]:.2f} s,"
                " against about 0.2 s from lift-off to the apex (`docs/model.md`, \"VS against cHS on the boom\")."
                " In the first hops it tucks at the flight's apex, in the obstacle hop"
                f" at once, and its slider moves {1000 * rows['VS'].get('slider_travel_mean', float('nan')):.1f} mm"
                " in an episode's hops on average"
                f" ({1000 * rows['cHS'].get('slider_travel_mean', float('nan')):.1f} mm for cHS): "
                + ("it never leaves the high setting in the hops, so on the boom VS hops at cHS's stiffness and clears"
                   " as cHS does, "
                   if rows["VS"].get("slider_travel_mean", 1.0) < 1e-3 else "")
                + f"its knee peaks in the tuck {vs_retract:+.0f} % against cHS (the paper: ≈ −50 %) and its knee"
                f" energy is {knee_energy:+.1f} % against cHS (the paper: −42.8 %; per phase in `docs/model.md`). The"
                " sensitivity table's slider-friction rows scale the breakaway beyond 70 mm by ±50 %.",
                f"* **Stiffness motor share.** By the paper's own Fig. 4c-d a VS hop's two switches cost at least"
                f" P_0·(t_LS→HS + t_HS→LS) = {P0_NO_LOAD:.2f} W × {SWITCH_TIME[('LS->HS', 'small')] + SWITCH_TIME[('HS->LS', 'small')]:.2f} s"
                f" = {cycle:.1f} J, so a 2.2 % share needs at least {needed:.0f} J per hop from the"
                f" joint motors; the model's VS leg draws {others['VS'] / hops_vs:.0f} J per landed hop from them"
                f" ({others['VS']:.1f} J in {hops_vs:.1f} hops) and its slider {rows['VS']['energy']['slider']:.1f} J"
                f" ({100 * rows['VS']['slider_share']:.1f} %): the paper's switching power and its 2.2 % share hold"
                f" together only if its joint motors drew {needed * hops_vs / max(others['VS'], 1e-9):.1f}× what the"
                " datasheet-motor model draws.",
                f"* **Stance power on the boom.** After the hops the leg holds its stance for"
                f" {hold:g} s (`stance_hold`, `docs/model.md`); VS commands low stiffness"
                " there (Fig. 7d) and the bench reads each mode's static power once the slider is at its setting."
                f" The knee's: cHS {static['cHS']:.2f} W, VS {static['VS']:.2f} W ({stance_change:+.0f} %; the paper:"
                " ≈ −68 %). Held still, a drive draws its copper loss R·I², quadratic in the torque it holds"
                " against the spring's, so a cut in the holding torque shows squared in the static power (the"
                " torques are in `docs/model.md`, \"VS against cHS on the boom\")."
                f" After {hold:g} s the stance is still settling;"
                " it is static after about 3 s, and the variant \"stance held 4 s\" below reads the settled stance"
                " (`docs/model.md`, \"How static the held stance is\")."]
    out += ["", "The modelling choices behind this are in `docs/model.md`."]
    return "\n".join(out)
