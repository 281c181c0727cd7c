"""The MJCF models: they compile, weigh what Table I says, put the foot where the
kinematics says, come to rest when dropped, and the boom's course is the paper's."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from vllsa_gym.envs import models
from vllsa_gym.envs.models import ModelIndices, load_model
from vllsa_gym.kinematics import foot_position
from vllsa_gym.params import JointMotorParams, LegParams

LEG = LegParams()
_DEG = math.pi / 180.0
_DROP_TIME = 3.0  # s, passive drop duration
_MAX_PENETRATION = 0.003  # m, "a few mm"
_REST_SPEED = 5e-3  # rad/s or m/s, largest joint speed that counts as at rest
_CONFIGS = [  # (θ_H, θ_K) [rad], Table I's range and beyond
    (25 * _DEG, 50 * _DEG),
    (0.775193, 1.550387),
    (60 * _DEG, 110 * _DEG),
    (-20 * _DEG, 70 * _DEG),
    (100 * _DEG, 137 * _DEG),
    (0.0, 0.0),
]


@pytest.fixture(scope="module", params=models.MODEL_NAMES)
def scene(request):
    model = load_model(request.param)
    return request.param, model, ModelIndices.from_model(model)


def _home(model, idx):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, idx.home_key)
    mujoco.mj_forward(model, data)
    return data


def _foot_in_hip_frame(data, idx):
    """(d, h, lateral) of the foot site relative to the hip site, in the hip frame."""
    rel = data.site_xmat[idx.hip_site].reshape(3, 3).T @ (data.site_xpos[idx.foot_site] - data.site_xpos[idx.hip_site])
    return rel[0], -rel[2], rel[1]


def test_leg_file_compiles_alone():
    with models.quiet_empty_prefix():
        model = mujoco.MjModel.from_xml_path(str(models.ASSETS_DIR / models.LEG_FILE))
    assert model.nq == 2 and model.nu == 2


def test_scene_compiles_with_named_parts(scene):
    name, model, idx = scene
    joints = [model.joint(i).name for i in range(model.njnt)]
    expected = {"inplace": ["rail", "hip", "knee"], "boom": ["yaw", "pitch", "hip", "knee"]}[name]
    assert joints == expected
    assert (idx.rail_qpos is not None) == (name == "inplace")
    assert (idx.yaw_qpos is not None) == (idx.pitch_qpos is not None) == (name == "boom")
    assert (idx.obstacle_geom is not None) == (name == "boom")
    assert model.opt.timestep == pytest.approx(0.0005)
    for act in (idx.hip_actuator, idx.knee_actuator):
        assert model.actuator_gear[act, 0] == 1.0
        np.testing.assert_array_equal(model.actuator_ctrlrange[act], [-35.0, 35.0])
    assert model.jnt_stiffness[model.joint("knee").id] == 0.0


def test_moving_mass_is_M1(scene):
    name, model, idx = scene
    assert model.body_subtreemass[idx.hip_body] == pytest.approx(LEG.M1, abs=1e-6)
    if name == "inplace":  # the rail moves exactly the leg
        assert model.body_subtreemass[model.body("carriage").id] == pytest.approx(LEG.M1, abs=1e-6)
    # the VLLSA (M2, stiffness motor m included) rides on the thigh; MjModel keeps only
    # body masses, so read the geoms' masses from the spec
    spec = models.load_spec(name)
    vllsa, motor = spec.geom("vllsa"), spec.geom("stiffness_motor")
    assert vllsa.mass + motor.mass == pytest.approx(LEG.M2, abs=1e-9)
    assert motor.mass == pytest.approx(LEG.m_stiffness_motor, abs=1e-9)
    for geom in (vllsa, motor):
        assert model.geom_bodyid[model.geom(geom.name).id] == model.body("thigh").id


def test_default_knee_range_is_table_I(scene):
    _, model, _ = scene
    # Table I's [50°, 110°] in the default knee reading, as the flexion the joint measures
    np.testing.assert_allclose(model.jnt_range[model.joint("knee").id], LEG.knee_range, atol=1e-6)


@pytest.mark.parametrize("theta_H, theta_K", _CONFIGS)
def test_joint_values_are_the_kinematics_angles(scene, theta_H, theta_K):
    name, model, idx = scene
    data = _home(model, idx)
    if name == "boom":  # the leg's frame turns with the boom: compare in the hip frame
        data.qpos[idx.yaw_qpos], data.qpos[idx.pitch_qpos] = 0.3, -0.1
    data.qpos[idx.hip_qpos], data.qpos[idx.knee_qpos] = theta_H, theta_K
    mujoco.mj_kinematics(model, data)
    d, h, lateral = _foot_in_hip_frame(data, idx)
    d_ref, h_ref = foot_position(theta_H, theta_K, LEG.L_T, LEG.L_S)
    assert d == pytest.approx(d_ref, abs=1e-9)
    assert h == pytest.approx(h_ref, abs=1e-9)
    assert lateral == pytest.approx(0.0, abs=1e-9)
    knee = data.site_xpos[idx.knee_site] - data.site_xpos[idx.hip_site]
    assert np.linalg.norm(knee) == pytest.approx(LEG.L_T, abs=1e-9)


def test_knee_motor_rotor_is_reflected_onto_the_knee(scene):
    """The four-bar's reading (docs/model.md): the knee rotor turns θ_H − 6·θ_K, so its armature enters M as
    I_r·[[1, −6], [−6, 36]], 36·I_r on θ_K, where the knee motor's torque acts; both rotors are the datasheet's."""
    name, model, idx = scene
    data = _home(model, idx)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    rotor = model.tendon_armature[model.tendon("knee_rotor").id]
    model_no = load_model(name)
    model_no.tendon_armature[:] = 0.0
    data_no = _home(model_no, idx)
    full_no = np.zeros_like(full)
    mujoco.mj_fullM(model_no, data_no, full_no)
    h, k = idx.hip_qvel, idx.knee_qvel
    diff = full - full_no
    np.testing.assert_allclose(diff[np.ix_([h, k], [h, k])], rotor * np.array([[1, -6], [-6, 36]]), atol=1e-12)
    motor = JointMotorParams()
    assert rotor == pytest.approx(motor.rotor_inertia)
    assert model.dof_armature[h] == pytest.approx(motor.rotor_inertia * motor.gear_ratio**2, rel=1e-3)
    assert model.dof_armature[k] == 0.0
    # the knee motor's actuator drives θ_K alone (its torque and its rotor on the same coordinate)
    knee = model.actuator("knee")
    assert model.actuator_trntype[knee.id] == mujoco.mjtTrn.mjTRN_JOINT
    assert model.actuator_trnid[knee.id, 0] == model.joint("knee").id


def test_home_stands_on_the_floor(scene):
    _, model, idx = scene
    data = _home(model, idx)
    radius = model.geom_size[idx.foot_geom, 0]
    assert data.site_xpos[idx.foot_site, 2] == pytest.approx(radius, abs=1e-5)
    d, _, _ = _foot_in_hip_frame(data, idx)
    assert d == pytest.approx(0.0, abs=1e-5)
    for j in range(model.njnt):
        if model.jnt_limited[j]:
            lo, hi = model.jnt_range[j]
            assert lo <= data.qpos[model.jnt_qposadr[j]] <= hi, model.joint(j).name


def _drop(model, idx, lift, yaw_brake=False):
    """No control for _DROP_TIME from home lifted by ``lift`` [m]; return data and the
    deepest penetration of any leg geom into the floor over the run."""
    if yaw_brake:
        model.dof_damping[idx.yaw_qvel] = 1e5  # a braked boom: the hip cannot run along the circle
    data = _home(model, idx)
    if idx.rail_qpos is not None:
        data.qpos[idx.rail_qpos] += lift
    else:
        data.qpos[idx.pitch_qpos] += math.asin(lift / models.BOOM_RADIUS)
    deepest = 0.0
    for _ in range(round(_DROP_TIME / model.opt.timestep)):
        mujoco.mj_step(model, data)
        for c in data.contact[: data.ncon]:
            if idx.floor_geom in (c.geom[0], c.geom[1]):
                deepest = max(deepest, -c.dist)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    return data, deepest


def _floor_contacts(model, data, idx):
    return {
        model.geom(int(c.geom[0] if c.geom[1] == idx.floor_geom else c.geom[1])).name
        for c in data.contact[: data.ncon]
        if idx.floor_geom in (c.geom[0], c.geom[1])
    }


@pytest.mark.slow
@pytest.mark.parametrize("name", models.MODEL_NAMES)
def test_passive_drop_comes_to_rest_on_the_foot(name):
    """Dropped 5 cm with no control, the leg folds onto its knee stop and rests on its foot.
    On the boom the yaw is braked: free, the limp leg is an inverted pendulum on a cart."""
    model = load_model(name)
    idx = ModelIndices.from_model(model)
    data, deepest = _drop(model, idx, lift=0.05, yaw_brake=(name == "boom"))
    assert deepest < _MAX_PENETRATION
    assert "foot" in _floor_contacts(model, data, idx)
    radius = model.geom_size[idx.foot_geom, 0]
    assert abs(data.site_xpos[idx.foot_site, 2] - radius) < _MAX_PENETRATION
    assert np.abs(data.qvel).max() < _REST_SPEED


@pytest.mark.slow
def test_free_boom_drop_stays_finite_and_settles():
    """Free boom, no control: the leg topples (nothing holds the limp hip), but nothing
    blows up, nothing sinks into the floor, and it comes to rest lying on the floor."""
    model = load_model("boom")
    idx = ModelIndices.from_model(model)
    data, deepest = _drop(model, idx, lift=0.05)
    assert deepest < _MAX_PENETRATION
    assert _floor_contacts(model, data, idx)
    assert np.abs(data.qvel).max() < _REST_SPEED


@pytest.mark.parametrize("kwargs,match", [
    (dict(name="boom", knee_side="behind"), r"knee_side='behind' is not valid; valid: one of \['trailing', 'leading'\]"),
    (dict(name="inplace", knee_side="trailing"), r"knee_side='trailing' is not valid for the 'inplace' scene"),
])
def test_bad_knee_side(kwargs, match):
    with pytest.raises(ValueError, match=match):
        load_model(**kwargs)


def test_boom_course():
    model = load_model("boom")
    idx = ModelIndices.from_model(model)
    data = _home(model, idx)
    assert data.qpos[idx.yaw_qpos] == 0.0 and data.qpos[idx.pitch_qpos] == 0.0
    hip = data.site_xpos[idx.hip_site]
    np.testing.assert_allclose(hip, [0.0, -models.BOOM_RADIUS, models.BOOM_PIVOT_HEIGHT], atol=1e-12)
    # the leg's x (the knee's side) is the tangent against increasing yaw: the knee trails; knee_side="leading"
    # turns the clamp back
    np.testing.assert_allclose(data.site_xmat[idx.hip_site].reshape(3, 3)[:, 0], [-1.0, 0.0, 0.0], atol=1e-12)
    leading = load_model("boom", knee_side="leading")
    lead_data = _home(leading, ModelIndices.from_model(leading))
    np.testing.assert_allclose(lead_data.site_xmat[idx.hip_site].reshape(3, 3)[:, 0], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(lead_data.site_xpos[idx.hip_site], hip, atol=1e-12)  # the same hip, turned
    face = data.site_xpos[model.site("obstacle_face").id]
    assert math.hypot(face[0], face[1]) == pytest.approx(models.BOOM_RADIUS, abs=1e-12)
    angle = math.atan2(face[0], -face[1])  # from the start direction (0, -1), positive with yaw
    assert models.BOOM_RADIUS * angle == pytest.approx(models.OBSTACLE_ARC, abs=1e-9)
    top = data.geom_xpos[idx.obstacle_geom, 2] + model.geom_size[idx.obstacle_geom, 2]
    assert top == pytest.approx(models.OBSTACLE_HEIGHT, abs=1e-12)
    # the near face of the box passes through the face site
    box = data.geom_xmat[idx.obstacle_geom].reshape(3, 3)
    near = data.geom_xpos[idx.obstacle_geom] - box[:, 0] * model.geom_size[idx.obstacle_geom, 0]
    assert box[:, 0] @ (face - near) == pytest.approx(0.0, abs=1e-12)
    # positive yaw runs the hip along the arc toward the obstacle
    data.qpos[idx.yaw_qpos] = models.OBSTACLE_ARC / models.BOOM_RADIUS
    mujoco.mj_kinematics(model, data)
    hip = data.site_xpos[idx.hip_site]
    assert math.atan2(hip[0], -hip[1]) == pytest.approx(angle, abs=1e-12)


def test_boom_balances_its_own_mass():
    model = load_model("boom")
    boom = model.body("boom").id
    np.testing.assert_allclose(model.body_ipos[boom], 0.0, atol=1e-12)  # own COM on the pitch axis
    assert model.body_mass[boom] > 0.0


def test_positive_pitch_raises_the_hip():
    model = load_model("boom")
    idx = ModelIndices.from_model(model)
    data = _home(model, idx)
    data.qpos[idx.pitch_qpos] = 0.1
    mujoco.mj_kinematics(model, data)
    expected = models.BOOM_PIVOT_HEIGHT + models.BOOM_RADIUS * math.sin(0.1)
    assert data.site_xpos[idx.hip_site, 2] == pytest.approx(expected, abs=1e-12)


def test_rail_value_is_hip_height():
    model = load_model("inplace")
    idx = ModelIndices.from_model(model)
    data = _home(model, idx)
    assert data.site_xpos[idx.hip_site, 2] == pytest.approx(data.qpos[idx.rail_qpos], abs=1e-12)


def test_knee_range_keyword_widens_the_stop():
    model = load_model("inplace", knee_range=models.KNEE_RANGE_RETRACT, hip_range=(-1.0, 2.5))
    np.testing.assert_allclose(model.jnt_range[model.joint("knee").id], models.KNEE_RANGE_RETRACT)
    np.testing.assert_allclose(model.jnt_range[model.joint("hip").id], [-1.0, 2.5])
    # the in-place retraction target of Fig. 6 is now reachable: θ_K = 2·acos(h_r / 0.7)
    assert 2 * math.acos(0.255 / (LEG.L_T + LEG.L_S)) < models.KNEE_RANGE_RETRACT[1]


@pytest.mark.parametrize("bad", [(2.0, 1.0), (-0.1, 1.0), (0.5, 4.0), (0.5, float("nan")), (1.0,), "wide"])
def test_bad_knee_range_raises(bad):
    with pytest.raises(ValueError, match="knee_range"):
        load_model("inplace", knee_range=bad)


def test_bad_model_name_lists_valid_names():
    with pytest.raises(ValueError, match="'inplace', 'boom'") as err:
        load_model("monopod")
    assert "monopod" in str(err.value)


def test_missing_asset_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(models, "ASSETS_DIR", tmp_path)
    with pytest.raises(FileNotFoundError, match="inplace.xml"):
        load_model("inplace")
