<!--
  Franka Panda picking and placing a cube, for mjxher's PandaPickAndPlace (panda-gym 3's
  PickAndPlace task): panda_push.xml with the gripper free.

  The arm (link0 ... link7, motors, joint ranges) is panda.xml's, copied as it is. The
  hand is split as panda-gym's URDF has it: the hand (0.81 kg) and two fingers (0.1 kg
  each) on prismatic joints 0.0584 m along the hand's z, range 0-0.04 m each, the
  inertias PyBullet computes from their collision shapes (getDynamicsInfo). At width 0
  the three make panda.xml's welded hand (tests/test_panda_pick_and_place.py checks
  mass, centre of mass and inertia).
  Finger motors: torque motors of panda-gym's force limit (170 N, its joint_forces);
  the env computes their forces every 2 ms step as PyBullet's position-control motors
  give them, one finger at a time (envs/panda_pick_and_place.py). The joint ranges are
  not limit constraints (limits are disabled, as for the arm): the finger motors stop
  each finger at its range, as Bullet's limit and motor solved together would
  leave a free finger, so no finger-finger contact is needed.
  Scene as panda_push.xml: the table a plane at z = 0 (see there), the floor only
  drawn, the 4 cm cube of 1 kg on a free joint, the goal a contact-free mocap box.
  Collision boxes: the hand's around panda-gym's hand.obj; each finger's from its pad
  (y = 0 of the finger frame) outward 0.02 m (the finger.obj hull is 0.014 m thick at
  the tip, 0.026 m at the root), 0.0538 m long from the joint, 0.021 m wide: the box
  of push's closed fingers, split at y = 0.
  Contacts: only the explicit pairs below (every geom has contype = conaffinity = 0):
  cube with table, each finger and hand; each finger with the table.
  Friction: Bullet's products of the bodies' lateral frictions (0.5, the fingers 1.0):
  cube-table 0.25, cube-fingers 0.5, cube-hand 0.25, fingers-table 0.5. Spinning
  friction: the fingers' 0.001 times the cube's 0 is 0 in Bullet, so condim 3.
  Finger-cube contacts are stiffer than MuJoCo's default (solref 0.008 s, not 0.02 s):
  the fingers close at up to ~5 m/s and squeeze at the motors' 170 N; on the default,
  their impact pressed them 12 mm into the cube for a step (width 0.016 m) and a held
  cube read 0.0386 m; at 0.008 s the impact leaves 0.037 m and a held cube reads
  0.0395-0.0397 m (C MuJoCo, the scripted picker). panda-gym's own fingers (the
  URDF's contact stiffness 30000 N/m, damping 1000) read 0.034-0.040 m, median 0.0369,
  while holding the lifted cube.
  Solver as panda_push.xml's: Newton, pyramidal cone, at most 20 iterations of 10
  line-search steps.
-->
<mujoco model="mjxher_panda_pick_and_place">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81" integrator="implicitfast" cone="pyramidal"
          iterations="20" ls_iterations="10">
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
    <geom name="floor" type="plane" pos="0 0 -0.4" size="3 3 0.01" rgba="0.15 0.15 0.15 1"/>
    <!-- the table top, z = 0: for collisions an unbounded plane (see above) -->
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
                    <!-- the hand alone (0.81 kg), PyBullet's inertia for panda_hand; the fingers
                         below bring it to panda.xml's welded hand at width 0 (tests check it) -->
                    <body name="hand" pos="0 0 0.107" euler="0 0 -0.7853981633974483">
                      <inertial pos="0 0 0.04" mass="0.81" diaginertia="0.00371911 0.00101616 0.00338832"/>
                      <geom type="box" pos="0 0 0.03" size="0.025 0.1 0.03"/>
                      <site name="grasp" pos="0 0 0.105" size="0.01" rgba="0 1 0 1"/>
                      <!-- collision box around panda-gym's hand.obj; group 3, so renders show the
                           arm's own geoms -->
                      <geom name="hand_collision" class="collision" pos="0 0 0.02" size="0.0316 0.104 0.046"/>
                      <!-- the fingers: the URDF's prismatic joints 0.0584 m along the hand's z,
                           opening along +y and -y; a finger's pad (its mesh's inner face) lies at
                           y = 0 of its frame, so the gap between the pads is the finger width -->
                      <body name="left_finger" pos="0 0 0.0584">
                        <joint name="finger1" type="slide" axis="0 1 0" range="0 0.04"/>
                        <inertial pos="0 0.01 0.02" mass="0.1" diaginertia="4.16814e-05 3.87378e-05 1.69354e-05"/>
                        <geom type="box" pos="0 0.008 0.025" size="0.01 0.008 0.023" class="dark"/>
                        <geom name="left_finger_collision" class="collision" pos="0 0.01 0.0269" size="0.0105 0.01 0.0269"/>
                      </body>
                      <body name="right_finger" pos="0 0 0.0584">
                        <joint name="finger2" type="slide" axis="0 -1 0" range="0 0.04"/>
                        <inertial pos="0 -0.01 0.02" mass="0.1" diaginertia="4.16814e-05 3.87378e-05 1.69354e-05"/>
                        <geom type="box" pos="0 -0.008 0.025" size="0.01 0.008 0.023" class="dark"/>
                        <geom name="right_finger_collision" class="collision" pos="0 -0.01 0.0269" size="0.0105 0.01 0.0269"/>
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
    <body name="object" pos="0 0 0.02">
      <freejoint name="object"/>
      <!-- 1 kg (push.py); a uniform cube's inertia m s^2 / 6, as Bullet computes it -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.000266667 0.000266667 0.000266667"/>
      <geom name="object" type="box" size="0.02 0.02 0.02" rgba="0.1 0.9 0.1 1"/>
    </body>
    <!-- the desired goal: a mocap body, so it lives in the MJX state and shows in renders -->
    <body name="target" mocap="true" pos="0 0 0.02">
      <geom type="box" size="0.02 0.02 0.02" rgba="0.1 0.9 0.1 0.3"/>
    </body>
  </worldbody>
  <contact>
    <pair geom1="object" geom2="table" condim="3" friction="0.25 0.25"/>
    <pair geom1="object" geom2="left_finger_collision" condim="3" friction="0.5 0.5" solref="0.008 1"/>
    <pair geom1="object" geom2="right_finger_collision" condim="3" friction="0.5 0.5" solref="0.008 1"/>
    <pair geom1="object" geom2="hand_collision" condim="3" friction="0.25 0.25"/>
    <pair geom1="left_finger_collision" geom2="table" condim="3" friction="0.5 0.5"/>
    <pair geom1="right_finger_collision" geom2="table" condim="3" friction="0.5 0.5"/>
  </contact>
  <actuator>
    <motor name="joint1" joint="joint1" ctrlrange="-87 87"/>
    <motor name="joint2" joint="joint2" ctrlrange="-87 87"/>
    <motor name="joint3" joint="joint3" ctrlrange="-87 87"/>
    <motor name="joint4" joint="joint4" ctrlrange="-87 87"/>
    <motor name="joint5" joint="joint5" ctrlrange="-12 12"/>
    <motor name="joint6" joint="joint6" ctrlrange="-120 120"/>
    <motor name="joint7" joint="joint7" ctrlrange="-120 120"/>
    <!-- the fingers' motors, N: panda-gym's joint_forces for joints 9 and 10 -->
    <motor name="finger1" joint="finger1" ctrlrange="-170 170"/>
    <motor name="finger2" joint="finger2" ctrlrange="-170 170"/>
  </actuator>
  <keyframe>
    <key name="neutral" qpos="0 0.41 0 -1.85 0 2.26 0.79 0 0 0 0 0.02 1 0 0 0"/>
  </keyframe>
</mujoco>
