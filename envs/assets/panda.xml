<!--
  Franka Emika Panda for MJX, written for mjxher's PandaReach (panda-gym's task).

  Kinematics: the joint frames of Franka's URDF (as panda-gym loads it), base at
  (-0.6, 0, 0); every joint turns about its local z. The hand sits on the flange
  0.107 m past joint 7, turned -pi/4 about z; the `grasp` site, 0.105 m further
  along the hand's z axis, is the end effector.
  Gripper: held closed, so the fingers are welded to the hand (nq = nv = 7).
  Inertia: link masses and centres of mass from Franka's published identified
  parameters, principal moments only (approximate; the task needs no more).
  Geoms are coarse capsules/boxes, visual only: contacts are disabled, since
  reaching needs none and MJX then skips collision detection.
  Gravity is on and cancelled by `gravcomp` on every moving body, so the arm
  holds any pose with ctrl = qpos and position tracking has no sag.
  Joint limits: kept as joint ranges, but enforced by clipping the servo targets
  (ctrlrange = range) instead of by limit constraints (flag limit="disable"): the
  stiff, overdamped servos never carry a joint noticeably past its target, and
  with no constraint at all MJX skips its constraint solver.
  Actuators: position servos. Per joint kp = M_ii w^2 and kv = 2 zeta M_ii w, with
  M_ii the joint-space inertia at the neutral pose (armature included), w = 200
  rad/s, zeta = 1.2: a 0.05 m ee target step is reached to within about 1 mm
  (0.049-0.051 m) in one env step of 20 x 2 ms = 0.04 s.
  Integrator: implicitfast. The servo damping kv is large next to the wrist's
  small inertia, which explicit (semi-implicit) Euler would only integrate stably
  for kv * dt / M < 2; implicitfast treats the velocity terms (kv, joint damping)
  implicitly, so it is stable for any kv. The stiffness kp stays explicit: the
  fastest coupled mode, sqrt(max eig M^-1 Kp), is at most 800 rad/s over the
  reference poses (omega dt = 1.6 < 2) and heavily overdamped.
-->
<mujoco model="mjxher_panda">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81" integrator="implicitfast">
    <flag contact="disable" limit="disable"/>
  </option>
  <default>
    <!-- armature: reflected rotor inertia; it also keeps the wrist's inertia from vanishing -->
    <joint axis="0 0 1" armature="0.1" damping="0"/>
    <geom contype="0" conaffinity="0" rgba="0.95 0.95 0.95 1"/>
    <default class="dark">
      <geom rgba="0.25 0.25 0.25 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom name="table" type="box" pos="-0.1 0 -0.01" size="0.55 0.35 0.01" rgba="0.8 0.8 0.8 1"/>
    <body name="link0" pos="-0.6 0 0">
      <inertial pos="-0.041 0 0.05" mass="0.63" diaginertia="0.0032 0.0039 0.0043"/>
      <geom type="capsule" fromto="0 0 0.05 0 0 0.14" size="0.06"/>
      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <joint name="joint1" range="-2.8973 2.8973"/>
        <inertial pos="0.0039 0.0021 -0.0476" mass="4.97" diaginertia="0.7034 0.7066 0.0091"/>
        <geom type="capsule" fromto="0 0 -0.19 0 0 -0.03" size="0.06"/>
        <body name="link2" euler="-1.5707963267948966 0 0" gravcomp="1">
          <joint name="joint2" range="-1.7628 1.7628"/>
          <inertial pos="-0.0031 -0.0287 0.0035" mass="0.65" diaginertia="0.0080 0.0281 0.0260"/>
          <geom type="capsule" fromto="0 0 -0.06 0 0 0.06" size="0.06"/>
          <geom type="capsule" fromto="0 0 0 0 -0.2 0" size="0.06"/>
          <body name="link3" pos="0 -0.316 0" euler="1.5707963267948966 0 0" gravcomp="1">
            <joint name="joint3" range="-2.8973 2.8973"/>
            <inertial pos="0.0275 0.0393 -0.0665" mass="3.23" diaginertia="0.0372 0.0362 0.0108"/>
            <geom type="capsule" fromto="0 0 -0.12 0 0 -0.03" size="0.06"/>
            <geom type="capsule" fromto="0 0 0 0.0825 0 0" size="0.055"/>
            <body name="link4" pos="0.0825 0 0" euler="1.5707963267948966 0 0" gravcomp="1">
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <inertial pos="-0.0532 0.1044 0.0275" mass="3.59" diaginertia="0.0259 0.0196 0.0283"/>
              <geom type="capsule" fromto="0 0 -0.05 0 0 0.05" size="0.055" class="dark"/>
              <geom type="capsule" fromto="0 0 0 -0.0825 0.1 0" size="0.055"/>
              <body name="link5" pos="-0.0825 0.384 0" euler="-1.5707963267948966 0 0" gravcomp="1">
                <joint name="joint5" range="-2.8973 2.8973"/>
                <inertial pos="-0.012 0.041 -0.0384" mass="1.23" diaginertia="0.0355 0.0295 0.0086"/>
                <geom type="capsule" fromto="0 0 -0.26 0 0 -0.05" size="0.05"/>
                <geom type="capsule" fromto="0 0.08 -0.13 0 0.08 0" size="0.03"/>
                <body name="link6" euler="1.5707963267948966 0 0" gravcomp="1">
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <inertial pos="0.0601 -0.0141 -0.0105" mass="1.67" diaginertia="0.0020 0.0044 0.0054"/>
                  <geom type="capsule" fromto="0 0 -0.04 0 0 0.02" size="0.05"/>
                  <geom type="capsule" fromto="0 0 0 0.088 0 0" size="0.045"/>
                  <body name="link7" pos="0.088 0 0" euler="1.5707963267948966 0 0" gravcomp="1">
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <inertial pos="0.0105 -0.0043 0.0616" mass="0.74" diaginertia="0.0125 0.0100 0.0048"/>
                    <geom type="cylinder" fromto="0 0 0 0 0 0.107" size="0.045" class="dark"/>
                    <!-- hand + both fingers (0.73 + 2 x 0.015 kg), welded closed -->
                    <body name="hand" pos="0 0 0.107" euler="0 0 -0.7853981633974483" gravcomp="1">
                      <inertial pos="-0.01 0 0.03" mass="0.76" diaginertia="0.0010 0.0025 0.0017"/>
                      <geom type="box" pos="0 0 0.03" size="0.025 0.1 0.03"/>
                      <geom type="box" pos="0 0.008 0.0834" size="0.01 0.008 0.023" class="dark"/>
                      <geom type="box" pos="0 -0.008 0.0834" size="0.01 0.008 0.023" class="dark"/>
                      <site name="grasp" pos="0 0 0.105" size="0.01" rgba="0 1 0 1"/>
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
  <actuator>
    <position name="joint1" joint="joint1" ctrlrange="-2.8973 2.8973" kp="88000" kv="1060"/>
    <position name="joint2" joint="joint2" ctrlrange="-1.7628 1.7628" kp="104000" kv="1250"/>
    <position name="joint3" joint="joint3" ctrlrange="-2.8973 2.8973" kp="63000" kv="760"/>
    <position name="joint4" joint="joint4" ctrlrange="-3.0718 -0.0698" kp="45000" kv="540"/>
    <position name="joint5" joint="joint5" ctrlrange="-2.8973 2.8973" kp="5100" kv="61"/>
    <position name="joint6" joint="joint6" ctrlrange="-0.0175 3.7525" kp="6200" kv="74"/>
    <position name="joint7" joint="joint7" ctrlrange="-2.8973 2.8973" kp="4300" kv="51"/>
  </actuator>
  <keyframe>
    <key name="neutral" qpos="0 0.41 0 -1.85 0 2.26 0.79" ctrl="0 0.41 0 -1.85 0 2.26 0.79"/>
  </keyframe>
</mujoco>
