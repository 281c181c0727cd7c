<!--
  Forward hopping on a boom (VLLSA paper, Sec. V-B, Fig. 7a): the hip of the VLLSA-leg
  is clamped to the end of a 2 m boom that turns about the centre post (hinge "yaw",
  vertical axis) and rises and falls (hinge "pitch", horizontal axis tangent to the
  circle).  The boom holds the hip's pitch; the leg's sagittal plane (hip x-z) is
  tangent to the circle, hip x (the knee's side) pointing against increasing yaw:
  the leg travels with its knee trailing, so the paper's d_e = 200 mm, d_r = 100 mm
  put the foot behind the hip as they stand (docs/model.md, "Forward gait (boom)";
  vllsa_gym.envs.models.load_model(knee_side="leading") turns the clamp back).

  World frame: the post's axis is the z axis; at yaw = 0 the boom points along -y and
  the hip sits at (0, -R, z_pivot), R = 2.0 m, z_pivot = 0.47 m, so the start's
  forward direction is world +x and the arc length run by the hip is s = R·yaw.

  Degrees of freedom (qpos order): yaw, pitch, hip, knee.
    yaw   [rad]: positive moves the leg forward (+x at the start), unlimited;
    pitch [rad]: positive raises the hip: hip height = z_pivot + R·sin(pitch).
  A pitch ≠ 0 rolls the leg's plane by that angle about the tangent (the boom carries
  no parallelogram); |pitch| < 0.1 rad in hopping (docs/mjcf.md).

  Boom (the body "boom", own mass only, centre of mass on the pitch axis):
    tube 1.2 kg from y = +0.5 to y = -1.9 m (centre of mass at y = -0.7 m),
    counterweight 2.1 kg at y = +0.4 m: 1.2·0.7 = 2.1·0.4 = 0.84 kg·m, so the boom
    balances its own mass (the leg's 3.82 kg is not balanced: it stands on its foot).
  Obstacle: 0.24 m high, 0.10 m deep, 0.50 m wide (radially), its near face on the
  radial line at yaw = 1.5 / R = 0.75 rad, i.e. 1.5 m of arc from the start.

  Start from the keyframe "home" (mj_resetDataKeyframe): qpos0 has the knee at 0.
-->
<mujoco model="vllsa_boom">
  <compiler angle="radian" autolimits="true"/>

  <!-- 0.5 ms: 2 physics steps per 1 kHz control tick; elliptic friction cones with
       impratio 10 keep a standing foot from creeping (docs/mjcf.md) -->
  <option timestep="0.0005" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <statistic center="0.6 -1.6 0.4" extent="2.5"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="120" elevation="-20" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <model name="vllsa_leg" file="vllsa_leg.xml"/>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
    <material name="obstacle" rgba="0.85 0.55 0.15 1"/>
  </asset>

  <default>
    <default class="scene">
      <!-- boom parts are visual only: they never collide -->
      <geom contype="0" conaffinity="0" group="1" rgba="0.6 0.6 0.62 1"/>
      <!-- bearing friction as a small viscous term [N·m·s/rad] (placeholder) -->
      <joint type="hinge" damping="0.05"/>
      <site group="4" rgba="1 0.4 0.1 1" size="0.01"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 -1 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane" contype="1" conaffinity="1"/>
    <geom name="post" class="scene" type="cylinder" fromto="0 0 0 0 0 0.43" size="0.04"/>

    <body name="hub" pos="0 0 0.47" childclass="scene">
      <joint name="yaw" axis="0 0 1"/>
      <!-- bearing block on the post (turns with the boom, on the yaw axis) -->
      <geom name="hub" type="cylinder" fromto="0 0 -0.04 0 0 0.04" size="0.035" mass="0.3"/>

      <body name="boom">
        <joint name="pitch" axis="-1 0 0" range="-0.2 0.4"/>
        <geom name="boom_tube" type="capsule" fromto="0 0.5 0 0 -1.9 0" size="0.015" mass="1.2"/>
        <geom name="counterweight" type="cylinder" fromto="0 0.37 0 0 0.43 0" size="0.06" mass="2.1"
          rgba="0.3 0.3 0.32 1"/>
        <!-- the clamp: the leg's hip frame at the boom's end, x tangent against the travel (the knee
             trails), y radial outward: turned a half turn about z -->
        <frame name="clamp" pos="0 -2.0 0" quat="0 0 0 1">
          <attach model="vllsa_leg" body="hip" prefix=""/>
        </frame>
      </body>
    </body>

    <!-- obstacle frame: turned about the post by 1.5 m / R = 0.75 rad; in it, x is the
         tangent and the near face is the plane x = 0 -->
    <body name="obstacle" euler="0 0 0.75">
      <geom name="obstacle" type="box" pos="0.05 -2.0 0.12" size="0.05 0.25 0.12" material="obstacle"
        contype="1" conaffinity="1"/>
      <site name="obstacle_face" pos="0 -2.0 0.12" group="4" size="0.01"/>
    </body>
  </worldbody>

  <keyframe>
    <!-- start: yaw 0, boom level, standing with h = h_e = 0.45 m (Fig. 7), foot under
         the hip: θ_K = 2 acos(0.45 / 0.7), θ_H = θ_K / 2; z_pivot = h + foot radius -->
    <key name="home" qpos="0 0 0.872574 1.745148"/>
  </keyframe>
</mujoco>
