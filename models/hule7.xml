<!--
  hule7: a plausible 7-DoF haptic upper-limb exoskeleton (HULE) for a RIGHT arm, with the
  operator's upper arm and forearm strapped to it and the hand on the handle.

  Kinematics follow Hejrati & Mattila, IEEE RA-L 2023, eq. 7: joints 1, 2, 3, 4, 6 rotate about
  their body's local z axis, joint 5 about local x, joint 7 about local y. The kinematics are set
  by orienting the bodies (euler, degrees, intrinsic x-y-z); every joint keeps its axis.
  The real ABLE / Haption data are not public: every number below is documented either by a source
  or as "assumption".

  World frame: z up, x forward, y to the person's left. Shoulder centre (intersection of the axes
  of j1, j2, j3) at the world origin. Units: m, kg, kg m^2, s, N, N m; angles in degrees in this
  file (compiler angle="degree"), radians in qpos / keyframes.

  Joint zero (q = 0) IS the start pose (encoder offsets chosen so): upper arm hanging 10 deg
  behind vertical, elbow flexed 100 deg so the forearm is horizontal and points forward, neutral
  grip (thumb up, palm facing medially = +y). Anatomical elbow flexion = q4 + 100 deg, shoulder
  flexion = q2 - 10 deg. So MuJoCo's qpos0 equals the "start" keyframe and mj_resetData is safe.

  At the start pose: elbow at (-0.05209, 0, -0.29544), wrist centre at (0.22791, 0, -0.29544),
  handle / "ee" site at (0.28791, 0, -0.29544) with the world orientation (identity).

  The base is fixed to the world. Everything is visual only: contacts are disabled (the virtual
  wall is rendered by the controller software, not by MuJoCo contacts).
-->
<mujoco model="hule7">
  <compiler angle="degree" autolimits="true" inertiafromgeom="auto"/>

  <!-- timestep 1e-4 s: physics at 10 kHz, 10x the 1 kHz control rate (docs/theory.md, "Sampled-data plant").
       implicitfast integrates joint damping implicitly. Gravity: standard 9.81 m/s^2. -->
  <option timestep="0.0001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <default>
    <!-- All geoms are visual only (contype = conaffinity = 0): their shapes, sizes, positions
         and colours, like the lights' positions, are drawing choices (assumption) and carry no
         inertia (every body has an explicit <inertial>). -->
    <geom contype="0" conaffinity="0" group="0"/>
    <default class="exo">
      <geom rgba="0.62 0.66 0.72 1"/>
    </default>
    <default class="motor">
      <geom type="cylinder" rgba="0.18 0.32 0.58 1"/>
    </default>
    <default class="skin">
      <geom rgba="0.94 0.76 0.64 0.45"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0.6 -0.8 1.2" dir="-0.4 0.6 -1" diffuse="0.8 0.8 0.8"/>
    <light name="fill" pos="-0.5 0.8 0.8" dir="0.4 -0.6 -0.6" diffuse="0.3 0.3 0.3"/>

    <!-- Operator's torso and head for context (visual only, not part of any tree). Positions:
         assumption, torso medial (+y) of the right shoulder. -->
    <geom name="torso" type="box" pos="-0.02 0.19 -0.22" size="0.1 0.15 0.26" rgba="0.94 0.76 0.64 0.25"/>
    <geom name="head" type="sphere" pos="-0.02 0.19 0.18" size="0.1" rgba="0.94 0.76 0.64 0.25"/>

    <!-- Fixed base: the exo's back frame behind the shoulder. It has no joint (welded to the
         world); its inertia is irrelevant for the dynamics (assumption, 3 kg). -->
    <body name="base" pos="0 0 0">
      <inertial pos="-0.2 0 0.05" mass="3" diaginertia="0.03 0.03 0.03"/>
      <geom class="exo" type="box" pos="-0.2 0 0.05" size="0.015 0.08 0.16"/>
      <geom class="exo" type="capsule" fromto="-0.2 0 0.05  -0.135 0 0.0" size="0.02"/>

      <!-- link1: shoulder abduction/adduction (j1). Local z = world -x (forward axis pointing
           back), so q1 > 0 is abduction of the right arm. Local x = world down, y = world right.
           euler "180 -90 0": from the world frame (see header). -->
      <body name="link1" pos="0 0 0" euler="180 -90 0">
        <!-- mass 2.0 kg: j1 actuator + bracket over the shoulder (assumption). CoM behind,
             right of and above the shoulder (assumption). Inertia: 0.10 x 0.12 x 0.20 m box,
             principal axes tilted (assumption), about the CoM, in link1 coordinates. -->
        <inertial pos="-0.05 0.06 0.1" mass="2.0"
                  fullinertia="0.008868 0.007875 0.004724 -0.0001199 0.0008573 0.001363"/>
        <!-- j1: range -20..90 deg (assumption, shoulder abduction), armature = rotor inertia
             1.34e-5 kg m^2 (RE40-class motor) x gear 50^2 = 0.0335 kg m^2 (assumption),
             viscous friction 0.5 N m s/rad (assumption), torque limit 60 N m (assumption). -->
        <joint name="j1" type="hinge" axis="0 0 1" limited="true" range="-20 90"
               armature="0.0335" damping="0.5" actuatorfrcrange="-60 60"/>
        <geom class="motor" fromto="0 0 0.09  0 0 0.16" size="0.042"/>
        <geom class="exo" type="capsule" fromto="0 0 0.125  -0.03 0.15 0.02" size="0.018"/>

        <!-- link2: shoulder flexion/extension (j2). Local z = world -y (right), so q2 > 0 is
             flexion (the arm swings forward). Local x = world down, y = world forward. -->
        <body name="link2" pos="0 0 0" euler="-90 0 0">
          <!-- mass 1.8 kg: j2 actuator lateral to the shoulder + bracket (assumption). CoM
               lateral of the shoulder (assumption). Inertia: 0.10 x 0.10 x 0.18 m box, tilted
               (assumption), about the CoM. -->
          <inertial pos="-0.02 -0.02 0.13" mass="1.8"
                    fullinertia="0.006259 0.006142 0.00332 -0.0001487 -0.000555 -0.0008147"/>
          <!-- j2: range -40..110 deg (assumption; anatomical flexion -50..100 deg), armature
               1.34e-5 x 50^2 = 0.0335 kg m^2 (assumption), damping 0.5 N m s/rad (assumption),
               torque limit 60 N m (assumption). -->
          <joint name="j2" type="hinge" axis="0 0 1" limited="true" range="-40 110"
                 armature="0.0335" damping="0.5" actuatorfrcrange="-60 60"/>
          <geom class="motor" fromto="0 0 0.12  0 0 0.19" size="0.042"/>
          <geom class="exo" type="capsule" fromto="0 0 0.14  0.08 -0.014 0.09" size="0.016"/>

          <!-- link3: upper arm, internal/external rotation (j3). Local z = along the upper arm
               from the elbow to the shoulder (10 deg behind vertical at q = 0), so q3 > 0 is
               internal rotation. Local x = forward, y = left (medial). -->
          <body name="link3" pos="0 0 0" euler="-90 -80 0">
            <!-- mass 1.8 kg: j3 ring bearing, lateral upper-arm bar, elbow actuator
                 (assumption). CoM behind and lateral of the upper arm, 0.16 m below the
                 shoulder (assumption). Inertia: 0.07 x 0.08 x 0.30 m box, tilted (assumption). -->
            <inertial pos="-0.02 -0.08 -0.16" mass="1.8"
                      fullinertia="0.01387 0.01391 0.002614 -0.0003664 0.002563 0.002074"/>
            <!-- j3: range -60..60 deg (assumption), armature = 3.45e-6 kg m^2 (RE30-class
                 rotor) x 50^2 = 0.008625 kg m^2 (assumption), damping 0.3 N m s/rad
                 (assumption), torque limit 40 N m (assumption). -->
            <joint name="j3" type="hinge" axis="0 0 1" limited="true" range="-60 60"
                   armature="0.008625" damping="0.3" actuatorfrcrange="-40 40"/>
            <!-- upper-arm cuff ring 0.08 m below the shoulder (assumption) -->
            <geom class="exo" type="cylinder" fromto="0 0 -0.07  0 0 -0.09" size="0.065"
                  rgba="0.62 0.66 0.72 0.5"/>
            <geom class="exo" type="capsule" fromto="0 -0.065 -0.08  0 -0.08 -0.3" size="0.016"/>
            <geom class="motor" fromto="0 -0.06 -0.3  0 -0.125 -0.3" size="0.036"/>

            <!-- Operator's upper arm, strapped to link3 (no joint: part of the true plant only).
                 de Leva (1996, J. Biomech. 29:1223, male): mass 2.71% of 75 kg = 2.03 kg; CoM
                 57.72% of the segment length from the shoulder: 0.5772 x 0.30 m = 0.1732 m;
                 radii of gyration 28.5% (about x, antero-posterior), 26.9% (about y,
                 medio-lateral), 15.8% (about z, longitudinal) of 0.30 m. -->
            <body name="human_upperarm" pos="0 0 0">
              <inertial pos="0 0 -0.1732" mass="2.03" diaginertia="0.01484 0.01322 0.004561"/>
              <geom class="skin" type="capsule" fromto="0 0 -0.02  0 0 -0.28" size="0.045"/>
            </body>

            <!-- link4: forearm, elbow flexion (j4), at the elbow 0.30 m (upper-arm length,
                 assumption close to de Leva's 0.282 m) below the shoulder along the arm.
                 Local z = world -y (right), so q4 > 0 is flexion. Local x = along the forearm
                 (forward), y = world up. -->
            <body name="link4" pos="0 0 -0.3" euler="90 0 10">
              <!-- mass 1.2 kg: lateral forearm bar and cuff (assumption). CoM 0.07 m distal,
                   0.07 m lateral (assumption). Inertia: 0.16 x 0.05 x 0.07 m box, tilted
                   (assumption). -->
              <inertial pos="0.07 0.01 0.07" mass="1.2"
                        fullinertia="0.001044 0.003021 0.002536 0.0001922 0.0007171 -1.592e-05"/>
              <!-- j4: range -90..40 deg (anatomical elbow flexion 10..140 deg, assumption),
                   armature 3.45e-6 x 60^2 = 0.01242 kg m^2 (assumption), damping 0.3
                   N m s/rad (assumption), torque limit 30 N m (assumption). -->
              <joint name="j4" type="hinge" axis="0 0 1" limited="true" range="-90 40"
                     armature="0.01242" damping="0.3" actuatorfrcrange="-30 30"/>
              <geom class="exo" type="capsule" fromto="0 0 0.07  0.16 0 0.07" size="0.015"/>
              <geom class="exo" type="capsule" fromto="0.16 0 0.07  0.16 0 0.055" size="0.015"/>

              <!-- Operator's forearm, strapped to link4 (no joint: true plant only). de Leva
                   (1996, male): mass 1.62% of 75 kg = 1.22 kg; CoM 45.74% of 0.28 m from the
                   elbow = 0.1281 m; radii of gyration 27.6% (about y, antero-posterior at the
                   start pose), 26.5% (about z, medio-lateral), 12.1% (about x, longitudinal)
                   of 0.28 m. -->
              <body name="human_forearm" pos="0 0 0">
                <inertial pos="0.1281 0 0" mass="1.22" diaginertia="0.0014 0.007286 0.006717"/>
                <geom class="skin" type="capsule" fromto="0.02 0 0  0.26 0 0" size="0.035"/>
              </body>

              <!-- link5: forearm rotation ring (j5) 0.16 m distal of the elbow (assumption),
                   rotating about the forearm's long axis = local x. At q = 0 the frame is
                   world-aligned. q5 > 0: rotation about the distal forearm axis (right-hand
                   rule; supination of the right forearm). -->
              <body name="link5" pos="0.16 0 0" euler="-90 0 0">
                <!-- mass 0.8 kg: ring bearing, j5 and j6 actuators (assumption). CoM distal,
                     lateral and above the forearm axis (assumption). Inertia: 0.08 x 0.10 x
                     0.10 m box, tilted (assumption). -->
                <inertial pos="0.04 -0.05 0.02" mass="0.8"
                          fullinertia="0.001311 0.001102 0.001108 4.243e-05 -5.619e-05 -1.098e-05"/>
                <!-- j5: range -80..80 deg (assumption, pronation/supination), armature
                     1.07e-6 kg m^2 (RE25-class rotor) x 60^2 = 0.003852 kg m^2 (assumption),
                     damping 0.1 N m s/rad (assumption), torque limit 10 N m (assumption). -->
                <joint name="j5" type="hinge" axis="1 0 0" limited="true" range="-80 80"
                       armature="0.003852" damping="0.1" actuatorfrcrange="-10 10"/>
                <geom class="exo" type="cylinder" fromto="-0.012 0 0  0.012 0 0" size="0.055"
                      rgba="0.62 0.66 0.72 0.5"/>
                <geom class="exo" type="capsule" fromto="0 -0.055 0  0.12 -0.06 0" size="0.012"/>
                <geom class="exo" type="capsule" fromto="0.12 -0.06 0  0.12 -0.06 0.07" size="0.012"/>
                <geom class="exo" type="capsule" fromto="0.12 -0.06 0.07  0.12 0 0.07" size="0.012"/>
                <geom class="motor" fromto="0.12 0 0.055  0.12 0 0.09" size="0.024"/>

                <!-- link6: wrist flexion/extension (j6) at the wrist centre, 0.28 m (forearm
                     length, assumption close to de Leva's 0.269 m) distal of the elbow. Local
                     z = world up, so q6 > 0 is flexion (hand towards the palm, +y). -->
                <body name="link6" pos="0.12 0 0">
                  <!-- mass 0.4 kg: wrist stage with the j7 actuator (assumption). Inertia:
                       0.05 x 0.07 x 0.06 m box, tilted (assumption). -->
                  <inertial pos="0.02 -0.04 0.02" mass="0.4"
                            fullinertia="0.0002724 0.0002071 0.0002538 -1.577e-05 -1.496e-05 4.924e-07"/>
                  <!-- j6: range -60..60 deg (assumption), armature 1.07e-6 x 40^2 =
                       0.001712 kg m^2 (assumption), damping 0.05 N m s/rad (assumption),
                       torque limit 10 N m (assumption). -->
                  <joint name="j6" type="hinge" axis="0 0 1" limited="true" range="-60 60"
                         armature="0.001712" damping="0.05" actuatorfrcrange="-10 10"/>
                  <geom class="exo" type="capsule" fromto="0 0 0.05  0 -0.05 0.05" size="0.01"/>
                  <geom class="exo" type="capsule" fromto="0 -0.05 0.05  0 -0.05 0" size="0.01"/>
                  <geom class="motor" fromto="0 -0.045 0  0 -0.085 0" size="0.022"/>

                  <!-- link7: wrist radial/ulnar deviation (j7) at the wrist centre. Local y =
                       world left, so q7 > 0 is ulnar deviation (hand down in the neutral grip).
                       Carries the force sensor and the handle. -->
                  <body name="link7" pos="0 0 0">
                    <!-- mass 0.3 kg: handle + 6-axis force sensor + bracket (assumption).
                         Inertia: 0.04 x 0.04 x 0.12 m box (vertical handle), tilted
                         (assumption). -->
                    <inertial pos="0.05 -0.02 -0.01" mass="0.3"
                              fullinertia="0.0003904 0.0003792 0.0001104 -1.416e-05 5.286e-05 7.759e-05"/>
                    <!-- j7: range -35..25 deg (assumption), armature 1.07e-6 x 40^2 =
                         0.001712 kg m^2 (assumption), damping 0.05 N m s/rad (assumption),
                         torque limit 10 N m (assumption). -->
                    <joint name="j7" type="hinge" axis="0 1 0" limited="true" range="-35 25"
                           armature="0.001712" damping="0.05" actuatorfrcrange="-10 10"/>
                    <geom class="exo" type="capsule" fromto="0 -0.07 0  0.06 -0.035 0" size="0.01"/>
                    <geom class="motor" fromto="0.06 -0.035 0  0.06 -0.02 0" size="0.022"
                          rgba="0.15 0.15 0.17 1"/>
                    <!-- handle: vertical grip 0.10 m long, radius 16 mm (assumption), its
                         centre 0.06 m distal of the wrist centre (mid-palm, assumption) -->
                    <geom name="handle" type="cylinder" fromto="0.06 0 -0.05  0.06 0 0.05" size="0.016"
                          rgba="0.12 0.12 0.14 1"/>
                    <!-- end effector = handle centre = force-sensor frame; world-aligned at
                         the start pose -->
                    <site name="ee" pos="0.06 0 0" size="0.008" rgba="1 0.5 0 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- Operator's hand (eq. 22, our reading: M_h X_h'' + B_h X_h' + K_h (X_h - X) = f_h):
         a point mass on three world-aligned slide joints, placed on the handle at the start
         pose (hand qpos = 0 there). Mass M_h = 0.45 kg (de Leva 1996: 0.61% of 75 kg).
         Joint damping = B_h = 8 N s/m per axis (assumption, order of magnitude of hand
         endpoint viscosity in Tsuji et al., Biol. Cybern. 72:475, 1995). Joint stiffness 0 by
         default: the runtime sets stiffness and springref to model the person's intent.
         Rotational inertia: irrelevant (slide joints only), a 0.045 m sphere (assumption).
         gravcomp="1": eq. 22 has no gravity term, the person carries the hand's own weight
         (assumption); set body_gravcomp to 0 to let the hand hang on the handle. -->
    <body name="human_hand" pos="0.2879055466999209 0 -0.2954423259036624" gravcomp="1">
      <inertial pos="0 0 0" mass="0.45" diaginertia="0.000365 0.000365 0.000365"/>
      <joint name="hx" type="slide" axis="1 0 0" damping="8" stiffness="0" limited="false"/>
      <joint name="hy" type="slide" axis="0 1 0" damping="8" stiffness="0" limited="false"/>
      <joint name="hz" type="slide" axis="0 0 1" damping="8" stiffness="0" limited="false"/>
      <geom class="skin" type="ellipsoid" size="0.045 0.028 0.05" rgba="0.94 0.76 0.64 0.55"/>
      <site name="hand" pos="0 0 0" size="0.006" rgba="0.9 0.2 0.2 1"/>
    </body>

    <!-- Desired end-effector position X_d, moved by the runtime (mocap, visual only). -->
    <body name="target" mocap="true" pos="0.2879055466999209 0 -0.2954423259036624">
      <geom name="target" type="sphere" size="0.012" rgba="0.2 0.85 0.3 0.6"/>
    </body>

    <!-- Virtual wall (eq. 28), drawn only: plane z = z_e, the wall occupies z < z_e. geom_pos of
         "wall" is a point on the surface (z component = z_e); its normal is the geom's local z.
         z_e = -0.33 m, 3.5 cm below the hand at the start pose (assumption); the runtime moves it
         through model.geom_pos. Size: 0.15 x 0.2 m half extents (assumption). -->
    <geom name="wall" type="plane" pos="0.28 0 -0.33" size="0.15 0.2 0.02" rgba="0.3 0.65 0.95 0.35"/>
  </worldbody>

  <tendon>
    <!-- Grip / palm soft tissue: zero-rest-length spring between the hand and the handle,
         force on the handle K_h (X_h - X). K_h = 2000 N/m (assumption: grip / soft-tissue
         stiffness), no damping (the hand's damping B_h sits on its slide joints). -->
    <spatial name="grip" stiffness="2000" damping="0" springlength="0" rgba="0.9 0.3 0.3 1" width="0.002">
      <site site="hand"/>
      <site site="ee"/>
    </spatial>
  </tendon>

  <actuator>
    <!-- One torque motor per joint, gear 1 (torque in N m). Limits = the assumed torque limits
         above (assumption: 60/60/40 N m shoulder, 30 N m elbow, 10 N m forearm and wrist). -->
    <motor name="m1" joint="j1" gear="1" ctrllimited="true" ctrlrange="-60 60" forcelimited="true" forcerange="-60 60"/>
    <motor name="m2" joint="j2" gear="1" ctrllimited="true" ctrlrange="-60 60" forcelimited="true" forcerange="-60 60"/>
    <motor name="m3" joint="j3" gear="1" ctrllimited="true" ctrlrange="-40 40" forcelimited="true" forcerange="-40 40"/>
    <motor name="m4" joint="j4" gear="1" ctrllimited="true" ctrlrange="-30 30" forcelimited="true" forcerange="-30 30"/>
    <motor name="m5" joint="j5" gear="1" ctrllimited="true" ctrlrange="-10 10" forcelimited="true" forcerange="-10 10"/>
    <motor name="m6" joint="j6" gear="1" ctrllimited="true" ctrlrange="-10 10" forcelimited="true" forcerange="-10 10"/>
    <motor name="m7" joint="j7" gear="1" ctrllimited="true" ctrlrange="-10 10" forcelimited="true" forcerange="-10 10"/>
  </actuator>

  <keyframe>
    <!-- start pose: robot joints j1..j7 = 0 (see header), hand joints hx, hy, hz = 0 (hand on
         the handle), target at the handle. -->
    <key name="start" qpos="0 0 0 0 0 0 0  0 0 0" mpos="0.2879055466999209 0 -0.2954423259036624" mquat="1 0 0 0"/>
  </keyframe>
</mujoco>
