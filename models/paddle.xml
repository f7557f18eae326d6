<!--
  paddle: a 1-DoF haptic device for closed-form checks (docs/theory.md, "Closed forms":
  Colgate & Schenkel passivity bound, Gil et al. / Hulin et al. stability bound).

  One slide joint "x" along world z, mass m = 0.2 kg, physical viscous damping b = 1 N s/m, no
  armature, no gravity (so the closed forms apply exactly), a force motor with gear 1.
  Units: m, kg, s, N.
-->
<mujoco model="paddle">
  <compiler angle="radian" autolimits="true" inertiafromgeom="auto"/>

  <!-- timestep 1e-4 s: physics at 10 kHz, 10x the 1 kHz control rate (docs/theory.md, "Sampled-data plant").
       gravity 0: the closed-form bounds assume none. -->
  <option timestep="0.0001" integrator="implicitfast" gravity="0 0 0">
    <flag contact="disable"/>
  </option>

  <default>
    <geom contype="0" conaffinity="0"/>
  </default>

  <worldbody>
    <light name="key" pos="0.4 -0.6 0.8" dir="-0.4 0.6 -0.8" diffuse="0.8 0.8 0.8"/>

    <!-- guide rail, visual only -->
    <geom name="rail" type="cylinder" fromto="-0.04 0 -0.15  -0.04 0 0.15" size="0.006" rgba="0.5 0.52 0.56 1"/>

    <body name="paddle" pos="0 0 0">
      <!-- m = 0.2 kg (docs/theory.md, "Closed forms"); rotational inertia irrelevant (one slide joint),
           a solid sphere of radius 0.026 m (assumption) -->
      <inertial pos="0 0 0" mass="0.2" diaginertia="5.4e-05 5.4e-05 5.4e-05"/>
      <!-- b = 1 N s/m (docs/theory.md, "Closed forms"), armature 0, range +-0.5 m (assumption: wide
           enough never to be reached in the checks) -->
      <joint name="x" type="slide" axis="0 0 1" limited="true" range="-0.5 0.5"
             damping="1" armature="0" actuatorfrcrange="-1000 1000"/>
      <geom name="paddle" type="box" size="0.03 0.03 0.005" rgba="0.18 0.32 0.58 1"/>
      <geom name="knob" type="cylinder" fromto="0 0 0.005  0 0 0.045" size="0.008" rgba="0.12 0.12 0.14 1"/>
      <site name="ee" pos="0 0 0" size="0.006" rgba="1 0.5 0 1"/>
    </body>

    <!-- Virtual wall (eq. 28), drawn only: plane z = z_e, the wall occupies z < z_e; geom_pos of
         "wall" is a point on the surface. z_e = -0.02 m (assumption); the runtime moves it
         through model.geom_pos. -->
    <geom name="wall" type="plane" pos="0 0 -0.02" size="0.08 0.08 0.02" rgba="0.3 0.65 0.95 0.35"/>
  </worldbody>

  <actuator>
    <!-- force motor, gear 1 (force in N); limits +-1000 N (assumption: large, never active) -->
    <motor name="m" joint="x" gear="1" ctrllimited="true" ctrlrange="-1000 1000"
           forcelimited="true" forcerange="-1000 1000"/>
  </actuator>

  <keyframe>
    <key name="start" qpos="0"/>
  </keyframe>
</mujoco>
