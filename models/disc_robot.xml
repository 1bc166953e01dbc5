<!-- Holonomic disc robot for the PSO-MFB testbed (see models/README.md).
     Units: metres, kilograms, seconds. The robot never turns (Assumption 4): two slide
     joints carry it in x and y, driven by velocity actuators with force limits. The
     rangefinder fan (12 sectors x rays_per_sector) is added by sim/scene.py, because
     dm_control.mjcf does not read <replicate>. -->
<mujoco model="disc_robot">
  <compiler angle="radian"/>
  <option timestep="0.005" integrator="implicitfast"/>
  <default>
    <joint damping="0.5" armature="0.01"/>
    <!-- kv = mass / lag and forcerange = +-mass * max_accel are set per scenario by
         sim/scene.py from [dynamics]; these are the ideal profile's values. -->
    <velocity kv="100" forcelimited="true" forcerange="-40 40"/>
  </default>
  <worldbody>
    <body name="robot" pos="0 0 0.1">
      <joint name="slide_x" type="slide" axis="1 0 0" limited="false"/>
      <joint name="slide_y" type="slide" axis="0 1 0" limited="false"/>
      <!-- radius is set from the scenario; mass fixed, inertia from the shape -->
      <geom name="body" type="cylinder" size="0.3 0.1" mass="5" rgba="0.15 0.45 0.85 1"
            contype="1" conaffinity="2" friction="0.5 0.005 0.0001" solref="0.01 1"/>
      <site name="centre" pos="0 0 0" size="0.02" rgba="1 1 1 1"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="vx" joint="slide_x"/>
    <velocity name="vy" joint="slide_y"/>
  </actuator>
</mujoco>
