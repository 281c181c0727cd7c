"""Numbers the VLLSA paper reports about its actuator, in SI units.

These are the targets of the calibration (:mod:`vllsa_gym.calibration`) and the
"paper" column of ``vllsa actuator``.  Sources are given per constant.
"""

from __future__ import annotations

import math

_DEG = math.pi / 180.0
_MM = 1e-3

# Sec. III-B, Fig. 4a: measured stiffness at q = 12° at the two slider ends.
MEASURED_STIFFNESS = (
    # (q [rad], x [m], K [N·m/rad])
    (12 * _DEG, 35 * _MM, 9.43),
    (12 * _DEG, 70 * _MM, 22.55),
)

# Fig. 6 and Fig. 7 captions: stiffness settings at q = 0 used for hopping [N·m/rad].
HOPPING_STIFFNESS = {
    "in-place low (cLS, VS flight)": 11.0,
    "in-place high (cHS, VS stance)": 24.0,
    "forward high (cHS, VS stance)": 65.0,
}

# Table II: upper end of the stiffness range [N·m/rad] and mean modulation speed [N·m/(rad·s)].
STIFFNESS_RANGE_MAX = 1787.0
MEAN_MODULATION_SPEED = 2961.7

# Remark 1: the spring torque at full crouch (q up to 20°) stays below the motors' nominal 8 N·m.
REMARK1_TORQUE_BOUND = 8.0
REMARK1_Q = 20 * _DEG

# Sec. III-C, Fig. 4c: LS (35 mm) <-> HS (70 mm) switching times [s] by deflection group.
SWITCH_STROKE = 0.035  # the slider travel of those switches, 70 mm - 35 mm [m]
SWITCH_Q_SMALL = tuple(d * _DEG for d in (0, 4, 8, 12))
SWITCH_Q_LARGE = tuple(d * _DEG for d in (16, 20))
SWITCH_TIME = {
    ("LS->HS", "small"): 0.20,
    ("HS->LS", "small"): 0.28,
    ("LS->HS", "large"): 0.29,
    ("HS->LS", "large"): 0.35,
}

# Sec. III-D, Fig. 4d and Table II: stiffness-motor electrical power [W].
P0_NO_LOAD = 23.48  # LS->HS at q = 0
P_MODULATION = 24.5  # Table II, mean modulation power (taken as the q = 0 mean of both directions)
P_LARGE_Q_INCREASE = 0.75  # +75 % for q in [12°, 20°], either direction
P_HOLD = 1.20  # Table II, static power to hold the stiffness
