<!--
  The hand of the Panda pushing a cube, for mjxher's PandaPush (panda-gym 3's Push task).

  Only the hand and the cube are simulated here. The arm's motion is computed in closed
  form (envs/arm.py: panda.xml's arm under PyBullet's motors, as panda-reach-analytic
  steps it); the hand rides three slide joints (world x, y, z) at the arm's grasp site,
  its orientation fixed at the IK's target (pointing down), and its motors drive it onto
  the arm's grasp site at the end of each 5 ms step (envs/panda_push.py). So nv is 3 + 6
  where the whole arm made it 7 + 6, and no motor code of the arm runs per MJX step.
  What that drops: the cube's push back on the arm (the hand's motors restore it within a
  step), the hand's tilt away from pointing down, and the arm's links (they touch
  nothing in panda-gym's tasks either).
  - qpos of the hand = the grasp site's world position (the body's origin is the site);
    its mass is panda.xml's welded hand and fingers (1.01 kg, its centre of mass 5.74 cm
    above the site) plus 2 kg of armature per slide: what the cube sees of the arm's
    inertia at the ee (a few kg in panda-gym's poses) before the motors react.
  - the table of panda-gym's Push scene, its top at z = 0, as an unbounded plane (a
    cube pushed past x = 0.25 or |y| = 0.35 stays on it; in panda-gym it falls). The
    fingers never touch it: the env keeps the hand's target 7.2 mm (the fingertips)
    above it, where panda-gym's table stops its fingers;
  - the object: a 0.04 m cube of 1 kg on a free joint (push.py); the goal's marker a
    mocap box with no contacts;
  - the closed fingers' collision shape: a capsule across them (hand y), radius 0.0105,
    the footprint of panda-gym's closed-finger box (2.1 x 4 cm, corners rounded), its
    lowest 2.1 cm at the fingertips: MJX's capsule-box test is 2 contacts where box-box
    is 4, and it spans the same heights of the cube whenever the fingers are low enough
    to push. The hand's box (4.6 cm above the fingertips, above an upright cube's top
    while the fingers are above the table) has no contact pair.
  Contacts: the two pairs below only (every geom has contype = conaffinity = 0). Friction:
  Bullet's products of the bodies' lateral frictions (cube-table 0.25, cube-fingers 0.5);
  condim 3 (the cube's spinning and rolling friction are 0 in Bullet).
  What MuJoCo changes: soft contacts (solref 0.02 s), a pyramidal cone, one convex problem
  per step (Newton), where Bullet solves hard contacts by sequential impulses.
-->
<mujoco model="mjxher_panda_push">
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
      <geom group="3" rgba="1 0.5 0 0.3"/>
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
      <inertial pos="0 0 0.0574" mass="1.01" diaginertia="0.00405899 0.00133015 0.00344219"/>
      <site name="grasp" size="0.01" rgba="0 1 0 1"/>
      <!-- the hand's frame as panda.xml's with the hand pointing down: z down, y to -y -->
      <body name="hand" pos="0 0 0.105" quat="0 1 0 0">
        <geom type="box" pos="0 0 0.03" size="0.025 0.1 0.03"/>
        <geom type="box" pos="0 0.008 0.0834" size="0.01 0.008 0.023" class="dark"/>
        <geom type="box" pos="0 -0.008 0.0834" size="0.01 0.008 0.023" class="dark"/>
        <geom name="fingers_collision" class="collision" type="capsule"
              fromto="0 -0.0095 0.1017 0 0.0095 0.1017" size="0.0105"/>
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
    <pair geom1="object" geom2="fingers_collision" condim="3" friction="0.5 0.5"/>
  </contact>
  <actuator>
    <!-- the hand's motors (N): the env sets the force that brings it onto the arm's site -->
    <motor name="hand_x" joint="hand_x" ctrlrange="-400 400"/>
    <motor name="hand_y" joint="hand_y" ctrlrange="-400 400"/>
    <motor name="hand_z" joint="hand_z" ctrlrange="-400 400"/>
  </actuator>
</mujoco>
