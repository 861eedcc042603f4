<!--
  Franka Emika Panda for MJX, written for mjxher's PandaReach (panda-gym's task).

  Kinematics: the joint frames of Franka's URDF (as panda-gym loads it), base at
  (-0.6, 0, 0); every joint turns about its local z. The hand sits on the flange
  0.107 m past joint 7, turned -pi/4 about z; the `grasp` site, 0.105 m further
  along the hand's z axis, is the end effector.
  Gripper: held closed, so the fingers are welded to the hand (nq = nv = 7).
  Inertia: panda-gym's arm as PyBullet simulates it: the masses and centres of
  mass of its URDF, and the principal inertias that PyBullet computes from the
  link's collision shape (it ignores the URDF's inertia tensors); the fingers' 0.1
  kg each are welded into the hand. No armature or joint damping, as in PyBullet.
  Over panda-gym's states the joint-space mass matrix equals PyBullet's
  (calculateMassMatrix) to 2e-8 relative.
  Geoms are coarse capsules/boxes, visual only (contype = conaffinity = 0), but
  for one contact pair: the closed fingers' collision box (panda_push.xml's, around
  panda-gym's finger meshes) with the table top, a plane at z = 0 (panda-gym's
  table, 1.1 x 0.7 x 0.4 centred at x = -0.3, top z = 0, as push's plane: it ends
  nowhere), friction 0.5 (Bullet's product of the fingers' 1.0 and the table's
  0.5), so that the fingers stop on the table as panda-gym's do. MJX tests that one
  box-plane pair in every 2 ms step; its solver works only while they touch.
  Gravity is on and uncompensated: the motors hold the arm, within their force
  limits, as in PyBullet.
  Joint limits: kept as joint ranges (TASKS.md's), enforced by clipping the joint
  targets instead of by limit constraints (flag limit="disable"), which would run
  the constraint solver in every step. Solver (for the fingers' one contact pair):
  Newton, at most 8 iterations of 5 line-search steps, tolerance 1e-6 (lower caps than
  panda_push.xml's 20 and 10, which its cube needs); contacts soft (solref 0.02 s), the
  cone pyramidal.
  Actuators: torque motors with panda-gym's force limits (its joint_forces, N m),
  as ctrlrange. The env computes their torques every 2 ms step (envs/arm.py,
  ArmDynamics.motor_torques): those of PyBullet's position-control motors, which
  panda-gym drives its arm with.
  Integrator: implicitfast; with no velocity-dependent actuator or joint force it
  is semi-implicit Euler, as PyBullet's.
-->
<mujoco model="mjxher_panda">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81" integrator="implicitfast" cone="pyramidal"
          iterations="8" ls_iterations="5" tolerance="1e-6">
    <flag limit="disable"/>
  </option>
  <default>
    <joint axis="0 0 1" armature="0" damping="0"/>
    <geom contype="0" conaffinity="0" rgba="0.95 0.95 0.95 1"/>
    <default class="dark">
      <geom rgba="0.25 0.25 0.25 1"/>
    </default>
    <default class="collision">
      <geom type="box" group="3" rgba="1 0.5 0 0.3"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <!-- the table top, z = 0: drawn 1.1 x 0.7, for collisions an unbounded plane -->
    <geom name="table" type="plane" pos="-0.3 0 0" size="0.55 0.35 0.01" rgba="0.8 0.8 0.8 1"/>
    <body name="link0" pos="-0.6 0 0">
      <inertial pos="-0.041 0 0.05" mass="0.63" diaginertia="0.0032 0.0039 0.0043"/>
      <geom type="capsule" fromto="0 0 0.05 0 0 0.14" size="0.06"/>
      <body name="link1" pos="0 0 0.333">
        <joint name="joint1" range="-2.8973 2.8973"/>
        <inertial pos="0 -0.04 -0.05" mass="2.7" diaginertia="0.0229713 0.0177688 0.0114841"/>
        <geom type="capsule" fromto="0 0 -0.19 0 0 -0.03" size="0.06"/>
        <body name="link2" euler="-1.5707963267948966 0 0">
          <joint name="joint2" range="-1.7628 1.7628"/>
          <inertial pos="0 -0.04 0.06" mass="2.73" diaginertia="0.0234909 0.0116129 0.0182282"/>
          <geom type="capsule" fromto="0 0 -0.06 0 0 0.06" size="0.06"/>
          <geom type="capsule" fromto="0 0 0 0 -0.2 0" size="0.06"/>
          <body name="link3" pos="0 -0.316 0" euler="1.5707963267948966 0 0">
            <joint name="joint3" range="-2.8973 2.8973"/>
            <inertial pos="0.01 0.01 -0.05" mass="2.04" diaginertia="0.0109205 0.0125805 0.0119681"/>
            <geom type="capsule" fromto="0 0 -0.12 0 0 -0.03" size="0.06"/>
            <geom type="capsule" fromto="0 0 0 0.0825 0 0" size="0.055"/>
            <body name="link4" pos="0.0825 0 0" euler="1.5707963267948966 0 0">
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <inertial pos="-0.03 0.03 0.02" mass="2.08" diaginertia="0.011335 0.0122486 0.0130568"/>
              <geom type="capsule" fromto="0 0 -0.05 0 0 0.05" size="0.055" class="dark"/>
              <geom type="capsule" fromto="0 0 0 -0.0825 0.1 0" size="0.055"/>
              <body name="link5" pos="-0.0825 0.384 0" euler="-1.5707963267948966 0 0">
                <joint name="joint5" range="-2.8973 2.8973"/>
                <inertial pos="0 0.04 -0.12" mass="3" diaginertia="0.0356765 0.029848 0.0128022"/>
                <geom type="capsule" fromto="0 0 -0.26 0 0 -0.05" size="0.05"/>
                <geom type="capsule" fromto="0 0.08 -0.13 0 0.08 0" size="0.03"/>
                <body name="link6" euler="1.5707963267948966 0 0">
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <inertial pos="0.04 0 0" mass="1.3" diaginertia="0.00342798 0.00511692 0.00598776"/>
                  <geom type="capsule" fromto="0 0 -0.04 0 0 0.02" size="0.05"/>
                  <geom type="capsule" fromto="0 0 0 0.088 0 0" size="0.045"/>
                  <body name="link7" pos="0.088 0 0" euler="1.5707963267948966 0 0">
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <inertial pos="0 0 0.08" mass="0.2" diaginertia="0.000361607 0.000362157 0.000592108"/>
                    <geom type="cylinder" fromto="0 0 0 0 0 0.107" size="0.045" class="dark"/>
                    <!-- hand + both fingers (0.81 + 2 x 0.1 kg), welded closed -->
                    <body name="hand" pos="0 0 0.107" euler="0 0 -0.7853981633974483">
                      <inertial pos="0 0 0.0476" mass="1.01" diaginertia="0.00405899 0.00133015 0.00344219"/>
                      <geom type="box" pos="0 0 0.03" size="0.025 0.1 0.03"/>
                      <geom type="box" pos="0 0.008 0.0834" size="0.01 0.008 0.023" class="dark"/>
                      <geom type="box" pos="0 -0.008 0.0834" size="0.01 0.008 0.023" class="dark"/>
                      <site name="grasp" pos="0 0 0.105" size="0.01" rgba="0 1 0 1"/>
                      <!-- the two closed fingers' collision box (panda_push.xml's); group 3 -->
                      <geom name="fingers_collision" class="collision" pos="0 0 0.0853" size="0.0105 0.02 0.0269"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <!-- the desired goal: a mocap body, so it lives in the MJX state and shows in renders -->
    <body name="target" mocap="true" pos="0 0 0.15">
      <geom type="sphere" size="0.02" rgba="0.1 0.9 0.1 0.3"/>
    </body>
  </worldbody>
  <contact>
    <pair geom1="fingers_collision" geom2="table" condim="3" friction="0.5 0.5"/>
  </contact>
  <actuator>
    <motor name="joint1" joint="joint1" ctrlrange="-87 87"/>
    <motor name="joint2" joint="joint2" ctrlrange="-87 87"/>
    <motor name="joint3" joint="joint3" ctrlrange="-87 87"/>
    <motor name="joint4" joint="joint4" ctrlrange="-87 87"/>
    <motor name="joint5" joint="joint5" ctrlrange="-12 12"/>
    <motor name="joint6" joint="joint6" ctrlrange="-120 120"/>
    <motor name="joint7" joint="joint7" ctrlrange="-120 120"/>
  </actuator>
  <keyframe>
    <key name="neutral" qpos="0 0.41 0 -1.85 0 2.26 0.79"/>
  </keyframe>
</mujoco>
