<!--
  wmm_gen3: a 4-wheel mecanum base carrying a Kinova Gen3 7-DoF arm and a cane handle.

  Written for wmm_qp from Kinova's published Gen3 kinematic and inertial parameters (the
  Gen3 user guide and its URDF; joint frames given there as URDF xyz + rpy are written here as
  pos + quat). The world frame, the mobile base frame and the arm base frame coincide at
  the start, as in the paper (sec. 4.1). Geometry is simple primitives, none in contact
  as written here (contype = conaffinity = 0): the simulated plant (wmm_qp/sim/plant_model.py)
  puts the geoms that wmm_gen3.toml's [collision] table names in contact with the floor,
  the obstacles and each other (its self pairs), and the clearance queries use the same
  geoms.

  Generalized coordinates q = [x_b, y_b, theta_b, q_1 .. q_7] (the paper's ordering).
  Base parameters (wheel radius, l1, l2) live in wmm_gen3.toml beside this file.
-->
<mujoco model="wmm_gen3">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>

  <default>
    <joint damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0" density="0"/>
    <default class="link">
      <geom type="capsule" size="0.04" rgba="0.82 0.84 0.86 1"/>
    </default>
    <default class="actuator_ring">
      <geom type="cylinder" size="0.047 0.03" rgba="0.25 0.27 0.30 1"/>
    </default>
    <default class="wheel">
      <geom type="cylinder" size="0.076 0.03" zaxis="0 1 0" rgba="0.15 0.15 0.15 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <!-- floor: wheel centres at z = -0.424 + 0.076 = -0.348 under the arm base frame -->
    <geom name="floor" type="plane" pos="0 0 -0.424" size="5 5 0.1" rgba="0.55 0.6 0.65 1"
          contype="1" conaffinity="1"/>

    <body name="mobile_base">
      <joint name="base_x" type="slide" axis="1 0 0"/>
      <joint name="base_y" type="slide" axis="0 1 0"/>
      <joint name="base_yaw" type="hinge" axis="0 0 1"/>
      <!-- chassis: its mass and inertia are what the plant's base drive moves -->
      <inertial pos="0 0 -0.2" mass="40" diaginertia="1.2 1.6 2.4"/>
      <geom name="chassis" type="box" pos="0.12 0 -0.22" size="0.38 0.26 0.09" rgba="0.20 0.35 0.55 1"/>
      <geom name="mast" type="cylinder" pos="0 0 -0.07" size="0.07 0.07" rgba="0.25 0.27 0.30 1"/>
      <!-- wheels at (+-l1 from the base centre along x, +-l2 along y), l1 = 0.25, l2 = 0.22 -->
      <body name="wheel_fl" pos="0.37 0.29 -0.348"><geom class="wheel" name="wheel_fl_geom"/></body>
      <body name="wheel_fr" pos="0.37 -0.29 -0.348"><geom class="wheel" name="wheel_fr_geom"/></body>
      <body name="wheel_bl" pos="-0.13 0.29 -0.348"><geom class="wheel" name="wheel_bl_geom"/></body>
      <body name="wheel_br" pos="-0.13 -0.29 -0.348"><geom class="wheel" name="wheel_br_geom"/></body>

      <body name="base_link">
        <inertial pos="-0.000648 -0.000166 0.084487" mass="1.697"
                  fullinertia="0.004622 0.004495 0.002079 9e-6 6e-5 9e-6"/>
        <geom class="actuator_ring" name="base_link_ring" pos="0 0 0.075" size="0.05 0.075"/>

        <body name="shoulder_link" pos="0 0 0.15643" quat="0 1 0 0">
          <joint name="joint_1" axis="0 0 1"/>
          <inertial pos="-2.3e-5 -0.010364 -0.07336" mass="1.3773"
                    fullinertia="0.00457 0.004831 0.001409 1e-6 2e-6 0.000448"/>
          <geom class="link" name="shoulder_capsule" fromto="0 0 0 0 0 -0.11"/>

          <body name="half_arm_1_link" pos="0 0.005375 -0.12838" quat="0.7071067811865476 0.7071067811865476 0 0">
            <joint name="joint_2" axis="0 0 1" range="-2.24 2.24"/>
            <inertial pos="-4.4e-5 -0.09958 -0.013278" mass="1.1636"
                      fullinertia="0.011088 0.001072 0.011255 5e-6 0 -0.000691"/>
            <geom class="actuator_ring" name="half_arm_1_ring"/>
            <geom class="link" name="half_arm_1_capsule" fromto="0 0 0 0 -0.21 0"/>

            <body name="half_arm_2_link" pos="0 -0.21038 -0.006375" quat="0.7071067811865476 -0.7071067811865476 0 0">
              <joint name="joint_3" axis="0 0 1"/>
              <inertial pos="-4.4e-5 -0.006641 -0.117892" mass="1.1636"
                        fullinertia="0.010932 0.011127 0.001043 0 -7e-6 0.000606"/>
              <geom class="link" name="half_arm_2_capsule" fromto="0 0 0 0 0 -0.21"/>

              <body name="forearm_link" pos="0 0.006375 -0.21038" quat="0.7071067811865476 0.7071067811865476 0 0">
                <joint name="joint_4" axis="0 0 1" range="-2.57 2.57"/>
                <inertial pos="-1.8e-5 -0.075478 -0.015006" mass="0.9302"
                          fullinertia="0.008147 0.000631 0.008316 -1e-6 0 -0.0005"/>
                <geom class="actuator_ring" name="forearm_ring"/>
                <geom class="link" name="forearm_capsule" size="0.035" fromto="0 0 0 0 -0.2 0"/>

                <body name="spherical_wrist_1_link" pos="0 -0.20843 -0.006375" quat="0.7071067811865476 -0.7071067811865476 0 0">
                  <joint name="joint_5" axis="0 0 1"/>
                  <inertial pos="1e-6 -0.009432 -0.063883" mass="0.6781"
                            fullinertia="0.001596 0.001607 0.000399 0 0 0.000256"/>
                  <geom class="link" name="wrist_1_capsule" size="0.033" fromto="0 0 0 0 0 -0.1"/>

                  <body name="spherical_wrist_2_link" pos="0 0.00017505 -0.10593" quat="0.7071067811865476 0.7071067811865476 0 0">
                    <joint name="joint_6" axis="0 0 1" range="-2.09 2.09"/>
                    <inertial pos="1e-6 -0.045483 -0.00965" mass="0.6781"
                              fullinertia="0.001641 0.00041 0.001641 0 0 -0.000278"/>
                    <geom class="actuator_ring" name="wrist_2_ring" size="0.04 0.03"/>
                    <geom class="link" name="wrist_2_capsule" size="0.033" fromto="0 0 0 0 -0.1 0"/>

                    <body name="bracelet_link" pos="0 -0.10593 -0.00017505" quat="0.7071067811865476 -0.7071067811865476 0 0">
                      <joint name="joint_7" axis="0 0 1"/>
                      <inertial pos="-0.000281 -0.011402 -0.029798" mass="0.5006"
                                fullinertia="0.000587 0.000369 0.000609 3e-6 3e-6 0.000118"/>
                      <geom class="actuator_ring" name="bracelet_ring" size="0.04 0.03" pos="0 0 -0.03"/>

                      <body name="end_effector" pos="0 0 -0.061525" quat="0 1 0 0">
                        <!-- F/T sensor + cane handle as one rigid body; its mass makes joint_2
                             carry 26 Nm at q0 (paper Fig. 11a); see tests/test_robot.py -->
                        <body name="handle">
                          <inertial pos="0 0 0.04" mass="1.70" diaginertia="0.0035 0.0035 0.0012"/>
                          <geom name="ft_sensor" type="cylinder" pos="0 0 0.0125" size="0.041 0.0125" rgba="0.6 0.6 0.62 1"/>
                          <geom name="handle_grip" type="capsule" fromto="0 -0.09 0.06 0 0.09 0.06" size="0.02" rgba="0.75 0.45 0.2 1"/>
                          <geom name="handle_post" type="cylinder" pos="0 0 0.04" size="0.015 0.02" rgba="0.3 0.3 0.3 1"/>
                          <site name="handle_site" pos="0 0 0" size="0.01" rgba="1 0 0 1"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
