<!--
  Franka Panda pushing a cube, for mjxher's PandaPush (panda-gym 3's Push task).

  The arm (link0 ... hand) is envs/assets/panda.xml's, copied as it is: kinematics,
  inertias, motors and joint ranges (tests/test_panda_push.py checks that the two
  compiled arms agree). Added here, for the push only:
  - the table of panda-gym's Push scene (core.py create_table(1.1, 0.7, 0.4,
    x_offset=-0.3)), its top at z = 0, as a plane: it ends nowhere, where
    panda-gym's ends at x = 0.25 and |y| = 0.35 (a cube pushed past them falls to
    its floor at z = -0.4, lost: the ee cannot go below z = 0). MJX's plane-box test
    is far cheaper than its box-box one (178 against 328 ms per 16-env step on 2
    CPU cores, with 4 and 100 solver iterations). The floor here is only drawn;
  - the object: a 0.04 m cube of 1 kg on a free joint (push.py), and the goal's
    marker, a mocap box with no contacts (panda-gym's ghost "target");
  - collision boxes for the hand and the two closed fingers, around panda-gym's
    collision meshes (their bounding boxes; the fingers' y half-width 0.02 m sits
    between the tip's 0.014 and the root's 0.026, since its hull tapers).
  Contacts: only the explicit pairs below (every geom has contype = conaffinity = 0),
  so MJX tests only these four pairs: cube with table, fingers and hand;
  fingers with the table (they stop the hand at the table as in panda-gym). The arm
  links touch nothing.
  Friction: Bullet multiplies the two bodies' lateral frictions (default 0.5; the
  fingers 1.0, set by panda-gym's Panda), MuJoCo takes the larger one: the pairs
  carry Bullet's products, cube-table 0.25, cube-fingers 0.5, cube-hand 0.25,
  fingers-table 0.5. Spinning and rolling friction are 0 in Bullet for the cube
  (their product with the cube's 0), so condim 3: sliding friction only.
  What MuJoCo changes: contacts are soft (solref 0.02 s, solimp's default impedance:
  a resting cube sinks a fraction of a millimetre), the friction cone is pyramidal and
  a single convex problem is solved per step (Newton), where Bullet solves hard
  contacts with sequential impulses (50 iterations, ERP/CFM). Solver: Newton, at
  most 20 iterations of 10 line-search steps (MuJoCo's 100 and 50 are never needed:
  over a scripted pushing episode C MuJoCo needs 2.5 on average, 13 at most). Capped
  at 4, a fifth of the steps stopped short; MJX and C then differed by up to 1 mm of
  cube motion in one 2 ms step, and the cube was kicked away. Bullet's default
  linear and angular body damping (0.04) are left out.
  Joint limits disabled as in panda.xml (the env clips the joint targets).
-->
<mujoco model="mjxher_panda_push">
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
                    <!-- hand + both fingers (0.81 + 2 x 0.1 kg), welded closed -->
                    <body name="hand" pos="0 0 0.107" euler="0 0 -0.7853981633974483">
                      <inertial pos="0 0 0.0476" mass="1.01" diaginertia="0.00405899 0.00133015 0.00344219"/>
                      <geom type="box" pos="0 0 0.03" size="0.025 0.1 0.03"/>
                      <geom type="box" pos="0 0.008 0.0834" size="0.01 0.008 0.023" class="dark"/>
                      <geom type="box" pos="0 -0.008 0.0834" size="0.01 0.008 0.023" class="dark"/>
                      <site name="grasp" pos="0 0 0.105" size="0.01" rgba="0 1 0 1"/>
                      <!-- push only: collision boxes around panda-gym's collision meshes (hand.obj, the
                           two closed finger.obj); group 3, so renders show the arm's own geoms -->
                      <geom name="hand_collision" class="collision" pos="0 0 0.02" size="0.0316 0.104 0.046"/>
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
    <pair geom1="object" geom2="hand_collision" condim="3" friction="0.25 0.25"/>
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
    <key name="neutral" qpos="0 0.41 0 -1.85 0 2.26 0.79 0 0 0.02 1 0 0 0"/>
  </keyframe>
</mujoco>
