<!--
  The hand of the Panda sliding a puck, for mjxher's PandaSlide (panda-gym 3's Slide task).

  panda_push.xml's hand (three slide joints at the closed-form arm's grasp site, its
  motors set by the env; the fingers a capsule) and, for the slide:
  - the table of panda-gym's Slide scene (create_table(1.4, 0.7, 0.4, x_offset=-0.1)):
    its top at z = 0, x in [-0.8, 0.6], |y| <= 0.35. MJX has no cylinder-box test, so
    the table is a plane: "table_top", on a mocap body, under the puck, which PandaSlide
    moves under the floor once the puck's centre is off the table, so the puck falls to
    the floor (z = -0.4) as in panda-gym and is lost (it does not tip over the edge
    first). The fingers never touch the table (the env keeps the hand 7.2 mm above it);
  - the object: a cylinder of radius 0.03 and height 0.03 (slide.py: object_size / 2 for
    both), 1 kg, on a free joint; the goal's marker a mocap cylinder with no contacts.
  Contacts: only the pairs below. Friction: Bullet's products of the lateral frictions
  (the puck 0.04, the table 0.5, the fingers 1.0): puck-table 0.02, puck-floor 0.02,
  puck-fingers 0.04; condim 3. Cone: elliptic (the pyramidal cone's sliding friction is
  anisotropic: mu g / sqrt 2 at 45 degrees to the contact frame's axes; Bullet's acts
  against the sliding velocity). Bullet's base damping (0.04 linear and quadratic) is a
  force on the puck that PandaSlide applies in each MJX step.
-->
<mujoco model="mjxher_panda_slide">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.005" gravity="0 0 -9.81" integrator="implicitfast" cone="elliptic"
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
    <geom name="table" type="plane" pos="-0.1 0 0" size="0.7 0.35 0.01" rgba="0.8 0.8 0.8 1"/>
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
    <body name="object" pos="0 0 0.03">
      <freejoint name="object"/>
      <!-- 1 kg; a uniform cylinder's inertia, m (3 r^2 + h^2) / 12 and m r^2 / 2, as Bullet's
           getDynamicsInfo reports it (3e-4, 3e-4, 4.5e-4) -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.0003 0.0003 0.00045"/>
      <geom name="object" type="cylinder" size="0.03 0.015" rgba="0.1 0.9 0.1 1"/>
    </body>
    <!-- the desired goal: a mocap body (the first: mocap_pos[0]), so it lives in the MJX state -->
    <body name="target" mocap="true" pos="0 0 0.03">
      <geom type="cylinder" size="0.03 0.015" rgba="0.1 0.9 0.1 0.3"/>
    </body>
    <!-- the table top under the puck (mocap_pos[1]): at z = 0 while the puck's centre is over the
         table, moved far down once it is not (PandaSlide._table_top), so the puck falls off -->
    <body name="table_top" mocap="true" pos="0 0 0">
      <geom name="table_top" type="plane" size="0.7 0.35 0.01" rgba="0 0 0 0"/>
    </body>
  </worldbody>
  <contact>
    <pair geom1="table_top" geom2="object" condim="3" friction="0.02 0.02"/>
    <pair geom1="floor" geom2="object" condim="3" friction="0.02 0.02"/>
    <pair geom1="fingers_collision" geom2="object" condim="3" friction="0.04 0.04"/>
  </contact>
  <actuator>
    <!-- the hand's motors (N): the env sets the force that brings it onto the arm's site -->
    <motor name="hand_x" joint="hand_x" ctrlrange="-400 400"/>
    <motor name="hand_y" joint="hand_y" ctrlrange="-400 400"/>
    <motor name="hand_z" joint="hand_z" ctrlrange="-400 400"/>
  </actuator>
</mujoco>
