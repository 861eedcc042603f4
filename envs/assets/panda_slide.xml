<!--
  Franka Panda sliding a puck, for mjxher's PandaSlide (panda-gym 3's Slide task).

  The arm (link0 ... hand) is envs/assets/panda.xml's, copied as it is (tests check
  that the compiled arms agree). Added here, for the slide only:
  - the table of panda-gym's Slide scene (core.py create_table(1.4, 0.7, 0.4,
    x_offset=-0.1)): its top at z = 0, x in [-0.8, 0.6], |y| <= 0.35. MJX has no
    cylinder-box collision test, so the table is a plane: "table" for the fingers
    (unbounded; they never reach its edges) and the plane of the mocap body
    "table_top" for the puck, which PandaSlide moves under the floor once the puck's
    centre is off the table, so the puck falls to the floor (z = -0.4) as in
    panda-gym and is lost. The puck does not tip over the edge first, nor touch the
    table's sides as it falls;
  - the object: a cylinder of radius 0.03 and height 0.03 (slide.py: object_size / 2
    for both), 1 kg, on a free joint; the goal's marker, a mocap cylinder with no
    contacts (panda-gym's ghost "target");
  - the fingers' collision shape: MJX has no box-cylinder test either, so the closed
    fingers are a capsule (capsule-cylinder is MJX's SDF test, capsule-plane an exact
    one): across the fingers (hand y), radius 0.0105, its footprint push.xml's finger
    box (2.1 x 4 cm, corners rounded), its lowest 2.1 cm (of the box's 5.4 cm) at the
    fingertips. With the fingers low enough to touch the puck's side (bottom below its
    top at 0.03), the capsule spans the same heights of the puck as the box would.
    The hand's box is left out: its bottom is 4.6 cm above the table when the fingers
    stand on it, above the upright puck's top (3 cm).
  Contacts: only the explicit pairs below (every geom has contype = conaffinity = 0):
  puck with its table plane, the floor and the fingers; fingers with the table.
  Friction: Bullet multiplies the two bodies' lateral frictions (default 0.5; the puck
  0.04, slide.py; the fingers 1.0, panda-gym's Panda), MuJoCo takes the larger one: the
  pairs carry Bullet's products, puck-table 0.02, puck-floor 0.02, puck-fingers 0.04,
  fingers-table 0.5. Bullet's spinning friction is the puck's 0 times the other's
  lateral friction plus the other's spinning friction times the puck's 0.04 (the
  fingers' 0.001: 4e-5), rolling 0: condim 3, sliding friction only.
  Cone: elliptic. MuJoCo's pyramidal cone makes sliding friction anisotropic (a puck
  sliding at 45 degrees to the contact frame's axes decelerates at mu g / sqrt 2, and
  at 23 degrees it curves toward an axis), where Bullet's friction acts against the
  sliding velocity; the elliptic cone gives mu g in every direction.
  Damping: Bullet's default base damping (0.04 linear and quadratic) slows a sliding
  puck by a fifth at 0.6 m/s; MuJoCo has none like it, so PandaSlide applies it as a
  force on the puck (xfrc_applied) in each 2 ms step.
  What else MuJoCo changes: soft contacts (solref 0.02 s, solimp's default), one
  convex problem per step (Newton, at most 20 iterations of 10 line-search steps),
  where Bullet solves hard contacts by sequential impulses.
  Joint limits disabled as in panda.xml (the env clips the joint targets).
-->
<mujoco model="mjxher_panda_slide">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81" integrator="implicitfast" cone="elliptic"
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
    <!-- the floor, z = -0.4 (slide.py create_plane(z_offset=-0.4)): where a puck off the table lands -->
    <geom name="floor" type="plane" pos="0 0 -0.4" size="3 3 0.01" rgba="0.15 0.15 0.15 1"/>
    <!-- the table top, z = 0, x in [-0.8, 0.6], |y| <= 0.35 (create_table(1.4, 0.7, 0.4, x_offset=-0.1)):
         for the fingers an unbounded plane; the puck's support is the plane of body "table_top" -->
    <geom name="table" type="plane" pos="-0.1 0 0" size="0.7 0.35 0.01" rgba="0.8 0.8 0.8 1"/>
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
                      <!-- slide only: the two closed fingers' lowest 2.1 cm as a capsule across them
                           (hand y), inside push.xml's finger box (0.0105 0.02 0.0269 at z 0.0853), its
                           bottom at the fingertips (z 0.1122); group 3, so renders show the arm's own geoms -->
                      <geom name="fingers_collision" class="collision" type="capsule"
                            fromto="0 -0.0095 0.1017 0 0.0095 0.1017" size="0.0105"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="object" pos="0 0 0.03">
      <freejoint name="object"/>
      <!-- 1 kg; a uniform cylinder's inertia, m (3 r^2 + h^2) / 12 and m r^2 / 2, as Bullet's
           getDynamicsInfo reports it (3e-4, 3e-4, 4.5e-4) -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.0003 0.0003 0.00045"/>
      <!-- radius 0.03, height 0.03 (slide.py: object_size / 2 for both; MJCF takes the half height) -->
      <geom name="object" type="cylinder" size="0.03 0.015" rgba="0.1 0.9 0.1 1"/>
    </body>
    <!-- the desired goal: a mocap body (the first: mocap_pos[0]), so it lives in the MJX state -->
    <body name="target" mocap="true" pos="0 0 0.03">
      <geom type="cylinder" size="0.03 0.015" rgba="0.1 0.9 0.1 0.3"/>
    </body>
    <!-- the table top under the puck (mocap_pos[1]): at z = 0 while the puck's centre is over the
         table, moved far down once it is not (PandaSlide._table_support), so the puck falls off -->
    <body name="table_top" mocap="true" pos="0 0 0">
      <geom name="table_top" type="plane" size="0.7 0.35 0.01" rgba="0 0 0 0"/>
    </body>
  </worldbody>
  <contact>
    <pair geom1="table_top" geom2="object" condim="3" friction="0.02 0.02"/>
    <pair geom1="floor" geom2="object" condim="3" friction="0.02 0.02"/>
    <pair geom1="fingers_collision" geom2="object" condim="3" friction="0.04 0.04"/>
    <pair geom1="table" geom2="fingers_collision" condim="3" friction="0.5 0.5"/>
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
    <key name="neutral" qpos="0 0.41 0 -1.85 0 2.26 0.79 0 0 0.03 1 0 0 0" mpos="0 0 0.03 0 0 0"/>
  </keyframe>
</mujoco>
