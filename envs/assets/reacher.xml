<!--
  Two-link planar reacher: the model of Gymnasium's Reacher-v5, written for MJX.

  Same bodies, joints, inertias (from geoms), armature, damping, limits,
  actuators and RK4 timestep as Gymnasium's reacher.xml. Differences, none of
  which changes the dynamics:
  - the target slide joints have no `ref` and no range: the target body sits at
    the origin, so qpos[2:4] is the target's world xy as in Gymnasium, and no
    force ever acts on the target (no contact, gravity along -z);
  - contacts are disabled: no geom pair in Gymnasium's model can collide
    (every arm geom has contype 0), so MJX need not run collision detection.
  Joint1's limit (-3, 3) is kept: the reference trajectories drive into it.
  Solver: warm starts off, 1 Newton iteration, no line-search steps. With one
  scalar constraint (joint1's limit), the limit is active at the unconstrained
  acceleration exactly where it is active at the solution, so one Newton step
  from there is exact. A warm start (the previous step's acceleration) often
  has the wrong active set: its first step only reaches the minimum along a
  line, and in float32 MJX rejects the second step, whose cost decrease is below
  the cost's rounding (the shoulder's acceleration was off by up to 0.7 rad/s^2).
  MuJoCo's defaults (100 iterations, 50 line-search steps, warm starts) stop
  within their tolerance of the same solution in float64 and only add loops,
  each a host round trip on a GPU; with these settings MJX's step has no loop.
  docs/REACHER.md has the measurements.
-->
<mujoco model="mjxher_reacher">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option gravity="0 0 -9.81" integrator="RK4" timestep="0.01" iterations="1" ls_iterations="0">
    <flag contact="disable" warmstart="disable"/>
  </option>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom contype="0" conaffinity="0" friction="1 0.1 0.1" rgba="0.7 0.7 0 1"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="1 1 10" rgba="0.9 0.9 0.9 1"/>
    <geom name="sideS" type="capsule" fromto="-.3 -.3 .01 .3 -.3 .01" size=".02" rgba="0.9 0.4 0.6 1"/>
    <geom name="sideE" type="capsule" fromto=".3 -.3 .01 .3 .3 .01" size=".02" rgba="0.9 0.4 0.6 1"/>
    <geom name="sideN" type="capsule" fromto="-.3 .3 .01 .3 .3 .01" size=".02" rgba="0.9 0.4 0.6 1"/>
    <geom name="sideW" type="capsule" fromto="-.3 -.3 .01 -.3 .3 .01" size=".02" rgba="0.9 0.4 0.6 1"/>
    <geom name="root" type="cylinder" fromto="0 0 0 0 0 0.02" size=".011" rgba="0.9 0.4 0.6 1"/>
    <body name="body0" pos="0 0 .01">
      <joint name="joint0" type="hinge" axis="0 0 1" limited="false"/>
      <geom name="link0" type="capsule" fromto="0 0 0 0.1 0 0" size=".01" rgba="0.0 0.4 0.6 1"/>
      <body name="body1" pos="0.1 0 0">
        <joint name="joint1" type="hinge" axis="0 0 1" range="-3.0 3.0"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0.1 0 0" size=".01" rgba="0.0 0.4 0.6 1"/>
        <body name="fingertip" pos="0.11 0 0">
          <geom name="fingertip" type="sphere" size=".01" rgba="0.0 0.8 0.6 1"/>
        </body>
      </body>
    </body>
    <body name="target" pos="0 0 .01">
      <joint name="target_x" type="slide" axis="1 0 0" limited="false" armature="0" damping="0"/>
      <joint name="target_y" type="slide" axis="0 1 0" limited="false" armature="0" damping="0"/>
      <geom name="target" type="sphere" size=".009" rgba="0.9 0.2 0.2 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="joint0" gear="200.0" ctrllimited="true" ctrlrange="-1.0 1.0"/>
    <motor joint="joint1" gear="200.0" ctrllimited="true" ctrlrange="-1.0 1.0"/>
  </actuator>
</mujoco>
