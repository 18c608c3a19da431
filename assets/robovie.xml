<!--
  Robovie (ATR), the humanoid of Shi et al., RSS 2013: 1.2 m tall, 0.3 m body radius, a 3-DOF
  head, two 4-DOF arms with 2-DOF hands, on a Pioneer 3-DX-like differential-drive base. The
  right hand carries a clip that holds an A5 flyer; a mobile printer sits at the right waist.

  Units: SI throughout (m, kg, s, rad, N, N m).
  Robot frame: origin on the floor midway between the driven wheels, x forward, y left, z up.
  The right arm's geometry is the one handing_sim/robot/arm.py computes with (SHOULDER_POS,
  UPPER_ARM_LENGTH, FOREARM_LENGTH; tests/test_arm.py checks they agree); the wheel radius and
  track are handing_sim/robot/base.py's WHEEL_RADIUS and WHEEL_TRACK.

  Collision bits (contype / conaffinity), so that each pair collides exactly when intended:
    1  static world (floor, walls, obstacles)        contype 1, conaffinity 0
    2  robot base (chassis, wheels, casters)          contype 2, conaffinity 1
    4  robot upper body, head and arms                contype 4, conaffinity 1
    8  pedestrians (added by handing_sim.world)       contype 8, conaffinity 6
  The robot touches the floor and walls, pedestrians touch the robot only, and the robot's own
  parts never touch each other.
-->
<mujoco model="robovie">
  <compiler angle="radian" autolimits="true"/>

  <!-- implicitfast: with Euler at 5 ms the velocity-servoed wheels tipped the robot within
       0.2 s; implicitfast integrates the actuators' damping implicitly and was stable at 2 and
       5 ms on these machines. 5 ms keeps a 30-pedestrian hall near 100x real time. -->
  <!-- Island discovery off: the robot is the scene's only kinematic tree with dofs (people and
       the flyer are mocap bodies), so every constraint falls in one island, whose solve is the
       whole model's, bit for bit; discovering it cost about 2 us of a 29 us step. -->
  <option timestep="0.005" integrator="implicitfast">
    <flag island="disable"/>
  </option>

  <default>
    <default class="robovie">
      <joint damping="0.1" armature="0.005"/>
      <site group="5" rgba="1 0.2 0.2 1"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" contype="4" conaffinity="1"/>
        <default class="base">
          <geom contype="2" conaffinity="1"/>
          <!-- Spheres, not cylinders: cylinder wheels made the base hop and slip. -->
          <default class="wheel">
            <geom type="sphere" size="0.0975" mass="1.0" friction="1.0 0.005 0.0001"/>
          </default>
          <!-- A contact takes the larger condim and, with priority, this geom's friction: the
               casters are frictionless point supports that never drag the base. -->
          <default class="caster">
            <geom type="sphere" size="0.04" mass="0.2" priority="1" condim="1" friction="0 0 0"/>
          </default>
        </default>
      </default>
      <default class="wheel_joint">
        <joint type="hinge" axis="0 1 0" damping="0.01" armature="0.01"/>
      </default>
      <!-- Arm and head servos: position loops, gravity held by the servo (gravcomp on the
           bodies), so the steady-state hand position is the commanded one. -->
      <default class="arm_joint">
        <joint damping="0.5" armature="0.01"/>
        <position kp="60" dampratio="1" inheritrange="1" forcerange="-12 12"/>
      </default>
      <default class="hand_joint">
        <joint damping="0.05" armature="0.001"/>
        <position kp="5" dampratio="1" inheritrange="1" forcerange="-2 2"/>
      </default>
      <default class="head_joint">
        <joint damping="0.3" armature="0.01"/>
        <position kp="30" dampratio="1" inheritrange="1" forcerange="-8 8"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="shell" rgba="0.93 0.93 0.95 1"/>
    <material name="dark" rgba="0.15 0.15 0.18 1"/>
    <material name="pioneer" rgba="0.75 0.1 0.1 1"/>
    <material name="eye" rgba="0.1 0.1 0.1 1"/>
    <material name="printer" rgba="0.3 0.3 0.35 1"/>
    <material name="paper" rgba="1 0.97 0.85 1"/>
  </asset>

  <worldbody>
    <body name="robovie" childclass="robovie">
      <freejoint name="root"/>
      <!-- Mass: Pioneer 3-DX 9 kg plus batteries and Robovie's upper body; about 40 kg in all. -->
      <geom name="chassis" class="base" type="cylinder" size="0.30 0.12" pos="0 0 0.19" mass="18"/>
      <geom class="visual" type="cylinder" size="0.30 0.12" pos="0 0 0.19" material="pioneer"/>
      <!-- Two casters, front and rear, so the 1.2 m upper body cannot pitch over. -->
      <geom name="caster_front" class="caster" pos="0.2 0 0.04"/>
      <geom name="caster_rear" class="caster" pos="-0.2 0 0.04"/>
      <geom name="torso" class="collision" type="capsule" fromto="0 0 0.40 0 0 0.85" size="0.16"
            mass="14"/>
      <geom class="visual" type="capsule" fromto="0 0 0.40 0 0 0.85" size="0.16" material="shell"/>
      <geom class="visual" type="box" size="0.12 0.2 0.08" pos="0 0 0.90" material="shell"/>
      <!-- The mobile printer at the right side of the waist; its output slot is where the right
           hand's flyer site is in arm.PRINTER_POSE. -->
      <geom name="printer" class="collision" type="box" size="0.09 0.10 0.055" pos="0.06 -0.26 0.42"
            mass="1.5"/>
      <geom class="visual" type="box" size="0.09 0.10 0.055" pos="0.06 -0.26 0.42"
            material="printer"/>
      <site name="printer_slot" pos="0.0894 -0.3149 0.4843" size="0.01"/>
      <!-- Follows the robot's centre of mass from behind and above; orientation fixed in the world. -->
      <camera name="tracking" mode="trackcom" pos="-3.0 0 2.0" xyaxes="0 -1 0 1.2 0 3"/>

      <body name="wheel_left" pos="0 0.165 0.0975">
        <joint name="wheel_left" class="wheel_joint"/>
        <geom name="wheel_left" class="wheel"/>
        <geom class="visual" type="cylinder" size="0.0975 0.025" zaxis="0 1 0" material="dark"/>
      </body>
      <body name="wheel_right" pos="0 -0.165 0.0975">
        <joint name="wheel_right" class="wheel_joint"/>
        <geom name="wheel_right" class="wheel"/>
        <geom class="visual" type="cylinder" size="0.0975 0.025" zaxis="0 1 0" material="dark"/>
      </body>

      <body name="neck" pos="0 0 1.02" gravcomp="1">
        <joint name="head_pan" class="head_joint" axis="0 0 1" range="-1.8 1.8"/>
        <geom class="visual" type="cylinder" size="0.03 0.03" pos="0 0 0" material="dark"/>
        <geom class="collision" type="sphere" size="0.03" mass="0.2"/>
        <body name="head_tilt" gravcomp="1">
          <!-- Positive tilt looks down. -->
          <joint name="head_tilt" class="head_joint" axis="0 1 0" range="-0.6 0.8"/>
          <geom class="collision" type="sphere" size="0.02" mass="0.1"/>
          <body name="head" gravcomp="1">
            <joint name="head_roll" class="head_joint" axis="1 0 0" range="-0.4 0.4"/>
            <geom name="head" class="collision" type="sphere" size="0.10" pos="0 0 0.08" mass="1.5"/>
            <geom class="visual" type="sphere" size="0.10" pos="0 0 0.08" material="shell"/>
            <geom class="visual" type="sphere" size="0.018" pos="0.088 0.04 0.09" material="eye"/>
            <geom class="visual" type="sphere" size="0.018" pos="0.088 -0.04 0.09" material="eye"/>
            <!-- The gaze site's x axis is where the robot looks. -->
            <site name="gaze" pos="0.095 0 0.09" size="0.01"/>
            <camera name="robot_eye" pos="0.1 0 0.09" xyaxes="0 -1 0 0 0 1" fovy="60"/>
          </body>
        </body>
      </body>

      <!-- Right arm (see handing_sim/robot/arm.py for the joint conventions). -->
      <body name="r_shoulder" pos="0 -0.21 1.0" gravcomp="1">
        <joint name="r_shoulder_pitch" class="arm_joint" axis="0 -1 0" range="-0.5 2.6"/>
        <geom class="collision" type="sphere" size="0.05" mass="0.3"/>
        <geom class="visual" type="sphere" size="0.05" material="shell"/>
        <body name="r_upper_arm" gravcomp="1">
          <joint name="r_shoulder_roll" class="arm_joint" axis="-1 0 0" range="-0.2 1.6"/>
          <joint name="r_upper_arm_roll" class="arm_joint" axis="0 0 1" range="-1.6 1.6"/>
          <geom name="r_upper_arm" class="collision" type="capsule" fromto="0 0 0 0 0 -0.24"
                size="0.04" mass="0.8"/>
          <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.24" size="0.04" material="shell"/>
          <body name="r_forearm" pos="0 0 -0.24" gravcomp="1">
            <joint name="r_elbow" class="arm_joint" axis="0 -1 0" range="0 2.3"/>
            <geom name="r_forearm" class="collision" type="capsule" fromto="0 0 0 0 0 -0.22"
                  size="0.035" mass="0.6"/>
            <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.22" size="0.035"
                  material="shell"/>
            <body name="r_hand" pos="0 0 -0.22" gravcomp="1">
              <!-- The yaw axis passes through the clip's flyer site, so the hand joints never
                   move the site: the arm's kinematics are the 4 arm joints alone. -->
              <joint name="r_hand_yaw" class="hand_joint" axis="0 0 1" range="-1.5 1.5"/>
              <geom name="r_hand" class="collision" type="box" size="0.025 0.035 0.04"
                    pos="0 0 -0.04" mass="0.2"/>
              <geom class="visual" type="box" size="0.025 0.035 0.04" pos="0 0 -0.04"
                    material="dark"/>
              <site name="r_clip" pos="0 0 -0.08" size="0.01"/>
              <body name="r_clip_jaw" pos="0.025 0 -0.06" gravcomp="1">
                <joint name="r_clip" class="hand_joint" axis="0 1 0" range="0 0.5"/>
                <geom class="collision" type="box" size="0.006 0.03 0.025" pos="0.006 0 -0.02"
                      mass="0.03"/>
                <geom class="visual" type="box" size="0.006 0.03 0.025" pos="0.006 0 -0.02"
                      material="dark"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- Left arm, mirrored: shoulder roll about +x so that positive still abducts outward. -->
      <body name="l_shoulder" pos="0 0.21 1.0" gravcomp="1">
        <joint name="l_shoulder_pitch" class="arm_joint" axis="0 -1 0" range="-0.5 2.6"/>
        <geom class="collision" type="sphere" size="0.05" mass="0.3"/>
        <geom class="visual" type="sphere" size="0.05" material="shell"/>
        <body name="l_upper_arm" gravcomp="1">
          <joint name="l_shoulder_roll" class="arm_joint" axis="1 0 0" range="-0.2 1.6"/>
          <joint name="l_upper_arm_roll" class="arm_joint" axis="0 0 1" range="-1.6 1.6"/>
          <geom name="l_upper_arm" class="collision" type="capsule" fromto="0 0 0 0 0 -0.24"
                size="0.04" mass="0.8"/>
          <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.24" size="0.04" material="shell"/>
          <body name="l_forearm" pos="0 0 -0.24" gravcomp="1">
            <joint name="l_elbow" class="arm_joint" axis="0 -1 0" range="0 2.3"/>
            <geom name="l_forearm" class="collision" type="capsule" fromto="0 0 0 0 0 -0.22"
                  size="0.035" mass="0.6"/>
            <geom class="visual" type="capsule" fromto="0 0 0 0 0 -0.22" size="0.035"
                  material="shell"/>
            <body name="l_hand" pos="0 0 -0.22" gravcomp="1">
              <joint name="l_hand_yaw" class="hand_joint" axis="0 0 1" range="-1.5 1.5"/>
              <geom name="l_hand" class="collision" type="box" size="0.025 0.035 0.04"
                    pos="0 0 -0.04" mass="0.2"/>
              <geom class="visual" type="box" size="0.025 0.035 0.04" pos="0 0 -0.04"
                    material="dark"/>
              <body name="l_fingers" pos="0.025 0 -0.06" gravcomp="1">
                <joint name="l_hand_grip" class="hand_joint" axis="0 1 0" range="0 0.8"/>
                <geom class="collision" type="box" size="0.006 0.03 0.025" pos="0.006 0 -0.02"
                      mass="0.03"/>
                <geom class="visual" type="box" size="0.006 0.03 0.025" pos="0.006 0 -0.02"
                      material="dark"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- The flyer: an A5 sheet (0.148 x 0.210 m; 80 g/m^2 paper, about 2.5 g, printed: 4 g).
         A mocap body that handing_sim.world places at its holder (the clip, then a
         pedestrian's hand) every step: paper cannot push anything, so it collides with nothing. -->
    <body name="flyer" mocap="true" pos="0 0 -1">
      <geom name="flyer" type="box" size="0.074 0.105 0.0005" mass="0.004" contype="0"
            conaffinity="0" group="1" material="paper"/>
    </body>
  </worldbody>

  <!-- Wheel servos: velocity loops (ctrl in rad/s). +-25 rad/s = 2.4 m/s at the rim, enough for
       the human givers' 1.5 m/s with 180 deg/s of turning on top; the force limit keeps the
       wheels below the tyre's friction so they do not spin. kv = 8 N m s/rad: with implicitfast
       a stiffer velocity loop (kv 20, 80) made the base run 0.04-0.18 m/s ahead of the wheel
       speeds while accelerating (measured); at 8 the base tracks the ramp within 0.005 m/s. -->
  <actuator>
    <velocity name="wheel_left" joint="wheel_left" kv="8" ctrlrange="-25 25" forcerange="-15 15"/>
    <velocity name="wheel_right" joint="wheel_right" kv="8" ctrlrange="-25 25" forcerange="-15 15"/>
    <position name="head_pan" joint="head_pan" class="head_joint"/>
    <position name="head_tilt" joint="head_tilt" class="head_joint"/>
    <position name="head_roll" joint="head_roll" class="head_joint"/>
    <position name="r_shoulder_pitch" joint="r_shoulder_pitch" class="arm_joint"/>
    <position name="r_shoulder_roll" joint="r_shoulder_roll" class="arm_joint"/>
    <position name="r_upper_arm_roll" joint="r_upper_arm_roll" class="arm_joint"/>
    <position name="r_elbow" joint="r_elbow" class="arm_joint"/>
    <position name="r_hand_yaw" joint="r_hand_yaw" class="hand_joint"/>
    <position name="r_clip" joint="r_clip" class="hand_joint"/>
    <position name="l_shoulder_pitch" joint="l_shoulder_pitch" class="arm_joint"/>
    <position name="l_shoulder_roll" joint="l_shoulder_roll" class="arm_joint"/>
    <position name="l_upper_arm_roll" joint="l_upper_arm_roll" class="arm_joint"/>
    <position name="l_elbow" joint="l_elbow" class="arm_joint"/>
    <position name="l_hand_yaw" joint="l_hand_yaw" class="hand_joint"/>
    <position name="l_hand_grip" joint="l_hand_grip" class="hand_joint"/>
  </actuator>

  <!-- home: standing on the floor at the origin, arms in arm.DEFAULT_POSE, head straight. -->
  <keyframe>
    <key name="home"
         qpos="0 0 0 1 0 0 0
               0 0
               0 0 0
               0 0.12 0 0.6 0 0
               0 0.12 0 0.6 0 0"
         ctrl="0 0
               0 0 0
               0 0.12 0 0.6 0 0
               0 0.12 0 0.6 0 0"/>
  </keyframe>
</mujoco>
