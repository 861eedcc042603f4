<!--
  The hand of the Panda picking and placing a cube, for mjxher's PandaPickAndPlace
  (panda-gym 3's PickAndPlace task): panda_push.xml's hand (three slide joints at the
  closed-form arm's grasp site, its motors set by the env) with the gripper free.

  The hand is split as panda-gym's URDF has it: the hand (0.81 kg) and two fingers (0.1
  kg each) on prismatic joints 0.0584 m along the hand's z, range 0-0.04 m each, the
  inertias PyBullet computes from their collision shapes (getDynamicsInfo); at width 0
  the three make panda.xml's welded hand (1.01 kg, its centre of mass 5.74 cm above the
  grasp site).
  Finger motors: torque motors of panda-gym's force limit (170 N, its joint_forces); the
  env computes their forces each MJX step as PyBullet's position-control motors give them,
  one finger at a time (envs/panda_pick_and_place.py). The joint ranges are not limit
  constraints: the finger motors stop each finger at its range.
  Scene as panda_push.xml: the table a plane at z = 0 (the fingers never touch it: the env
  keeps the hand 7.2 mm above it), the 4 cm cube of 1 kg on a free joint, the goal a
  contact-free mocap box. Collision boxes: each finger's from its pad (y = 0 of the finger
  frame) outward 0.02 m, 0.0538 m long from the joint, 0.021 m wide: the box of panda-gym's
  closed fingers, split at y = 0 (boxes, so that the grip holds flat faces). The hand's
  box (3.9 cm above the grasp site, above a grasped cube's top) has no contact pair.
  Contacts: only the pairs below: cube with table and each finger. Friction: Bullet's
  products of the lateral frictions (0.5, the fingers 1.0): cube-table 0.25, cube-fingers
  0.5; condim 3. Finger-cube contacts at MuJoCo's default solref (0.02 s; written out):
  squeezed at the motors' 170 N, a held, lifted cube reads 0.038-0.040 m wide (panda-gym's
  own fingers 0.034-0.040 m), and one MJX step from C's state stays at float32's rounding;
  at 0.01 s (the stiffest MuJoCo allows at 5 ms) it read 0.0395-0.040 m but the grip's
  stiffness made one step's median gap 5e-6 m (object) against C.
-->
<mujoco model="mjxher_panda_pick_and_place">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.005" gravity="0 0 -9.81" integrator="implicitfast" cone="pyramidal"
          iterations="20" ls_iterations="10">
    <flag limit="disable"/>
  </option>
  <size nuserdata="14"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.95 0.95 0.95 1"/>
    <joint type="slide" armature="2" damping="0"/>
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
    <geom name="table" type="plane" pos="-0.3 0 0" size="0.55 0.35 0.01" rgba="0.8 0.8 0.8 1"/>
    <!-- the arm's base, drawn only -->
    <geom type="cylinder" pos="-0.6 0 0.07" size="0.06 0.07" rgba="0.95 0.95 0.95 1"/>
    <body name="ee">
      <joint name="hand_x" axis="1 0 0"/>
      <joint name="hand_y" axis="0 1 0"/>
      <joint name="hand_z" axis="0 0 1"/>
      <inertial pos="0 0 0.065" mass="0.81" diaginertia="0.00371911 0.00101616 0.00338832"/>
      <site name="grasp" size="0.01" rgba="0 1 0 1"/>
      <!-- the hand's frame as panda.xml's with the hand pointing down: z down, y to -y -->
      <body name="hand" pos="0 0 0.105" quat="0 1 0 0">
        <geom type="box" pos="0 0 0.03" size="0.025 0.1 0.03"/>
        <body name="left_finger" pos="0 0 0.0584">
          <joint name="finger1" axis="0 1 0" range="0 0.04" armature="0"/>
          <inertial pos="0 0.01 0.02" mass="0.1" diaginertia="4.16814e-05 3.87378e-05 1.69354e-05"/>
          <geom type="box" pos="0 0.008 0.025" size="0.01 0.008 0.023" class="dark"/>
          <geom name="left_finger_collision" class="collision" pos="0 0.01 0.0269" size="0.0105 0.01 0.0269"/>
        </body>
        <body name="right_finger" pos="0 0 0.0584">
          <joint name="finger2" axis="0 -1 0" range="0 0.04" armature="0"/>
          <inertial pos="0 -0.01 0.02" mass="0.1" diaginertia="4.16814e-05 3.87378e-05 1.69354e-05"/>
          <geom type="box" pos="0 -0.008 0.025" size="0.01 0.008 0.023" class="dark"/>
          <geom name="right_finger_collision" class="collision" pos="0 -0.01 0.0269" size="0.0105 0.01 0.0269"/>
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
    <pair geom1="object" geom2="left_finger_collision" condim="3" friction="0.5 0.5" solref="0.02 1"/>
    <pair geom1="object" geom2="right_finger_collision" condim="3" friction="0.5 0.5" solref="0.02 1"/>
  </contact>
  <actuator>
    <!-- the hand's motors (N): the env sets the force that brings it onto the arm's site -->
    <motor name="hand_x" joint="hand_x" ctrlrange="-400 400"/>
    <motor name="hand_y" joint="hand_y" ctrlrange="-400 400"/>
    <motor name="hand_z" joint="hand_z" ctrlrange="-400 400"/>
    <motor name="finger1" joint="finger1" ctrlrange="-170 170"/>
    <motor name="finger2" joint="finger2" ctrlrange="-170 170"/>
  </actuator>
</mujoco>
