<!-- afmpc biped: 10 torque-controlled joints (5 per leg, Unitree A1 motors), line feet, 11.0 kg.
     The single description of the robot: MuJoCo simulates it and Pinocchio builds its model from it.
     Frames: x forward, y left, z up. Trunk body origin = trunk CoM. Leg order: L then R, each
     hip_yaw (z), hip_roll (x), thigh (y), knee (y), ankle (y). Nominal stance: thigh 0.785, knee -1.571,
     ankle 0.785 rad puts the trunk CoM 0.548 m above flat soles. -->
<mujoco model="afmpc_biped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast" cone="elliptic" impratio="10">
    <flag multiccd="enable"/>
  </option>
  <default>
    <joint damping="0.02" armature="0.005" limited="true"/>
    <default class="hip_yaw"><joint axis="0 0 1" range="-0.52 0.52"/></default>
    <default class="hip_roll"><joint axis="1 0 0" range="-0.31 0.31"/></default>
    <default class="thigh"><joint axis="0 1 0" range="-2.09 2.09"/></default>
    <default class="knee"><joint axis="0 1 0" range="-2.79 -0.26"/></default>
    <default class="ankle"><joint axis="0 1 0" range="-1.31 1.31"/></default>
    <default class="visual"><geom contype="0" conaffinity="0" group="1" density="0" rgba="0.25 0.27 0.3 1"/></default>
    <default class="leg_collision"><geom type="capsule" size="0.018" contype="1" conaffinity="0" group="3" density="0" rgba="0.5 0.52 0.55 1"/></default>
    <default class="foot"><geom type="capsule" size="0.01" contype="1" conaffinity="0" density="0" friction="1.0 0.02 0.001" rgba="0.85 0.35 0.1 1" condim="6" solref="0.004 1" solimp="0.95 0.99 0.001"/></default>
  </default>
  <worldbody>
    <body name="trunk" pos="0 0 0.6">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="5.8" diaginertia="0.04435 0.05315 0.02139"/>
      <geom name="trunk" type="box" size="0.07 0.1 0.12" pos="0 0 -0.02" contype="1" conaffinity="0" density="0" rgba="0.2 0.4 0.75 1"/>
      <site name="trunk_imu" pos="0 0 0" size="0.01"/>

      <body name="L_hip_yaw_link" pos="0 0.047 -0.1265">
        <joint name="L_hip_yaw" class="hip_yaw"/>
        <inertial pos="0.02 0.0075 -0.035" mass="0.64" diaginertia="6e-4 6e-4 4e-4"/>
        <geom class="visual" type="cylinder" size="0.03 0.02" pos="0 0 -0.02"/>
        <body name="L_hip_roll_link" pos="0.0465 0.015 -0.0705">
          <joint name="L_hip_roll" class="hip_roll"/>
          <inertial pos="-0.03 0.009 0" mass="0.58" diaginertia="4e-4 5e-4 4e-4"/>
          <geom class="visual" type="cylinder" size="0.03 0.025" euler="0 1.5708 0"/>
          <body name="L_thigh_link" pos="-0.06 0.018 0">
            <joint name="L_thigh" class="thigh"/>
            <inertial pos="0 0 -0.04" mass="1.23" diaginertia="2.5e-3 2.5e-3 1.2e-3"/>
            <geom class="visual" type="cylinder" size="0.045 0.03" euler="1.5708 0 0"/>
            <geom class="leg_collision" fromto="0 0 -0.03 0 0 -0.2"/>
            <body name="L_calf_link" pos="0 0 -0.22">
              <joint name="L_knee" class="knee"/>
              <inertial pos="0 0 -0.11" mass="0.09" diaginertia="3.7e-4 3.7e-4 1e-5"/>
              <geom class="leg_collision" size="0.012" fromto="0 0 -0.02 0 0 -0.2"/>
              <body name="L_foot_link" pos="0 0 -0.22">
                <joint name="L_ankle" class="ankle"/>
                <inertial pos="0.02 0 -0.03" mass="0.06" diaginertia="1e-5 8e-5 8e-5"/>
                <geom name="L_foot" class="foot" fromto="-0.04 0 -0.03 0.08 0 -0.03"/>
                <geom class="visual" type="box" size="0.012 0.01 0.015" pos="0 0 -0.015"/>
                <site name="L_foot_center" pos="0 0 -0.04" size="0.006"/>
                <site name="L_toe" pos="0.08 0 -0.04" size="0.004"/>
                <site name="L_heel" pos="-0.04 0 -0.04" size="0.004"/>
              </body>
            </body>
          </body>
          <site name="L_hip" pos="-0.06 0.018 0" size="0.008"/>
        </body>
      </body>

      <body name="R_hip_yaw_link" pos="0 -0.047 -0.1265">
        <joint name="R_hip_yaw" class="hip_yaw"/>
        <inertial pos="0.02 -0.0075 -0.035" mass="0.64" diaginertia="6e-4 6e-4 4e-4"/>
        <geom class="visual" type="cylinder" size="0.03 0.02" pos="0 0 -0.02"/>
        <body name="R_hip_roll_link" pos="0.0465 -0.015 -0.0705">
          <joint name="R_hip_roll" class="hip_roll"/>
          <inertial pos="-0.03 -0.009 0" mass="0.58" diaginertia="4e-4 5e-4 4e-4"/>
          <geom class="visual" type="cylinder" size="0.03 0.025" euler="0 1.5708 0"/>
          <body name="R_thigh_link" pos="-0.06 -0.018 0">
            <joint name="R_thigh" class="thigh"/>
            <inertial pos="0 0 -0.04" mass="1.23" diaginertia="2.5e-3 2.5e-3 1.2e-3"/>
            <geom class="visual" type="cylinder" size="0.045 0.03" euler="1.5708 0 0"/>
            <geom class="leg_collision" fromto="0 0 -0.03 0 0 -0.2"/>
            <body name="R_calf_link" pos="0 0 -0.22">
              <joint name="R_knee" class="knee"/>
              <inertial pos="0 0 -0.11" mass="0.09" diaginertia="3.7e-4 3.7e-4 1e-5"/>
              <geom class="leg_collision" size="0.012" fromto="0 0 -0.02 0 0 -0.2"/>
              <body name="R_foot_link" pos="0 0 -0.22">
                <joint name="R_ankle" class="ankle"/>
                <inertial pos="0.02 0 -0.03" mass="0.06" diaginertia="1e-5 8e-5 8e-5"/>
                <geom name="R_foot" class="foot" fromto="-0.04 0 -0.03 0.08 0 -0.03"/>
                <geom class="visual" type="box" size="0.012 0.01 0.015" pos="0 0 -0.015"/>
                <site name="R_foot_center" pos="0 0 -0.04" size="0.006"/>
                <site name="R_toe" pos="0.08 0 -0.04" size="0.004"/>
                <site name="R_heel" pos="-0.04 0 -0.04" size="0.004"/>
              </body>
            </body>
          </body>
          <site name="R_hip" pos="-0.06 -0.018 0" size="0.008"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="L_hip_yaw_motor" joint="L_hip_yaw" ctrlrange="-33.5 33.5" forcerange="-33.5 33.5" forcelimited="true" ctrllimited="true"/>
    <motor name="L_hip_roll_motor" joint="L_hip_roll" ctrlrange="-33.5 33.5" forcerange="-33.5 33.5" forcelimited="true" ctrllimited="true"/>
    <motor name="L_thigh_motor" joint="L_thigh" ctrlrange="-50 50" forcerange="-50 50" forcelimited="true" ctrllimited="true"/>
    <motor name="L_knee_motor" joint="L_knee" ctrlrange="-50 50" forcerange="-50 50" forcelimited="true" ctrllimited="true"/>
    <motor name="L_ankle_motor" joint="L_ankle" ctrlrange="-33.5 33.5" forcerange="-33.5 33.5" forcelimited="true" ctrllimited="true"/>
    <motor name="R_hip_yaw_motor" joint="R_hip_yaw" ctrlrange="-33.5 33.5" forcerange="-33.5 33.5" forcelimited="true" ctrllimited="true"/>
    <motor name="R_hip_roll_motor" joint="R_hip_roll" ctrlrange="-33.5 33.5" forcerange="-33.5 33.5" forcelimited="true" ctrllimited="true"/>
    <motor name="R_thigh_motor" joint="R_thigh" ctrlrange="-50 50" forcerange="-50 50" forcelimited="true" ctrllimited="true"/>
    <motor name="R_knee_motor" joint="R_knee" ctrlrange="-50 50" forcerange="-50 50" forcelimited="true" ctrllimited="true"/>
    <motor name="R_ankle_motor" joint="R_ankle" ctrlrange="-33.5 33.5" forcerange="-33.5 33.5" forcelimited="true" ctrllimited="true"/>
  </actuator>
</mujoco>
