"""The leg's lumped inertia parameters from the MuJoCo model, the source of
:data:`vllsa_gym.leg_dynamics.LEG_INERTIA` (the robot's copy; a test checks that they agree)."""

from __future__ import annotations

import math
from functools import lru_cache

import mujoco
import numpy as np

from vllsa_gym.envs.models import ModelIndices, load_model
from vllsa_gym.leg_dynamics import LegInertia, check_mount


@lru_cache(maxsize=None)
def inertia_from_model(mount: str) -> LegInertia:
    """The :class:`~vllsa_gym.leg_dynamics.LegInertia` of the leg on ``mount`` (one of
    :data:`~vllsa_gym.leg_dynamics.MOUNTS`), from its MuJoCo model.

    a1..a4 from MuJoCo's joint-space inertia of the leg's two joints (bodies, joint armature and the knee
    rotor's tendon) at θ_K = 0 and 90°; b1, b2 from the thigh's and shank's masses and centres of mass;
    W = J_b·M_b⁻¹·J_bᵀ from the mount's joints (M_b their inertia with the leg locked at the home pose,
    J_b how they move the hip site in its own x-z plane).

    Raises:
        ValueError: for another ``mount`` (the message lists the valid ones), or a link whose centre of
            mass is off its axis (the lumped model has them on it).
    """
    check_mount(mount)
    model = load_model(mount)
    idx = ModelIndices.from_model(model)
    data = mujoco.MjData(model)
    legs = [idx.hip_qvel, idx.knee_qvel]
    base = [k for k in range(model.nv) if k not in legs]

    def full_inertia(theta_H: float | None = None, theta_K: float | None = None) -> np.ndarray:
        mujoco.mj_resetDataKeyframe(model, data, idx.home_key)
        if theta_H is not None:
            data.qpos[idx.hip_qpos], data.qpos[idx.knee_qpos] = theta_H, theta_K
        mujoco.mj_forward(model, data)
        matrix = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, matrix)
        return matrix

    straight, bent = (full_inertia(0.0, k)[np.ix_(legs, legs)] for k in (0.0, math.pi / 2))
    thigh, shank = (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in ("thigh", "shank"))
    for body in (thigh, shank):
        if abs(model.body_ipos[body][0]) > 1e-9:
            raise ValueError(f"body {model.body(body).name!r}: centre of mass {model.body_ipos[body]} is off "
                             "the link's axis; valid: on the axis (x = 0)")
    m_T, m_S = float(model.body_mass[thigh]), float(model.body_mass[shank])
    L_T = -float(model.body_pos[shank][2])
    b1 = m_T * -float(model.body_ipos[thigh][2]) + m_S * L_T
    b2 = m_S * -float(model.body_ipos[shank][2])
    home = full_inertia()
    jac = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac, None, idx.hip_site)
    frame = data.site_xmat[idx.hip_site].reshape(3, 3)
    moves = (frame.T @ jac)[[0, 2]][:, base]  # the hip's (x, z) velocity per mount joint rate
    mobility = moves @ np.linalg.solve(home[np.ix_(base, base)], moves.T)
    return LegInertia(a1=float(bent[0, 0]), a2=float(straight[1, 1]), a3=float(straight[0, 0] - bent[0, 0]) / 2.0,
                      a4=float(-bent[0, 1]), b1=b1, b2=b2, w_xx=float(mobility[0, 0]),
                      w_xz=float(0.5 * (mobility[0, 1] + mobility[1, 0])), w_zz=float(mobility[1, 1]))
