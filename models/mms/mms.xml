<!--
  MMS: four-wheel skid-steering mobile robot (SSMR) of "Trajectory Tracking of Underactuated
  Skid-Steering Robot". The robot alone; models/mms/scene.xml adds the floor and light.

  Frames: the chassis body origin is the centre of mass (COM) of the whole robot; x forward, y left,
  z up. Wheels in the paper's order: 1 fl (+a, +c), 2 rl (-b, +c), 3 rr (-b, -c), 4 fr (+a, -c),
  a = b = 0.075 m, c = 0.125 m, r = 0.0625 m. Every number that Python uses (a, b, c, r, masses,
  motor limits, friction, time step) is read from the compiled model; see models/mms/README.md for
  the parameter table, its sources, and the measurements behind the tyre model.

  Each wheel: chassis -> <wheel>_wheel (hinge about body y: the spin, driven by a DC motor). The
  contact geom is a sphere of the wheel radius (one point contact right below the wheel centre, as
  in the paper's model); the cylinder is visual only. The tyre's compliance is the soft contact
  (solref/solimp of class wheel_contact), see README.md.
-->
<mujoco model="mms">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="1"/>

  <default>
    <default class="mms">
      <default class="wheel">
        <!-- wheel spin: reflected rotor inertia of the gear motor as armature (assumed). -->
        <joint type="hinge" axis="0 1 0" armature="0.002" damping="0" frictionloss="0"/>
        <default class="wheel_contact">
          <!-- priority 1: the wheel's own friction mu_i wins over the floor's in every contact.
               condim 3: point contact with Coulomb sliding friction (the paper's model).
               The tyre: soft contact, solref 10 ms / critical damping, and solimp whose
               impedance rises from 0.1 at first touch to 0.95 at 1 mm of penetration. A stiff
               contact (solimp 0.9 ..) makes the sliding wheels hop while skid-turning (N_i = 0 in
               ~40 % of steps); this one keeps N_i > 1 N in every step measured (README.md). -->
          <geom type="sphere" size="0.0625" mass="0.5" priority="1" condim="3"
                friction="0.7 0.005 0.0001" solref="0.01 1" solimp="0.1 0.95 0.001"
                contype="2" conaffinity="1" group="3" rgba="0.2 0.2 0.2 0.3"/>
        </default>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.0625 0.02" euler="1.5707963267948966 0 0" mass="0"
                contype="0" conaffinity="0" group="1" rgba="0.1 0.1 0.1 1"/>
        </default>
      </default>
      <default class="motor">
        <!-- DC gear motor (assumed): nominal = "voltage stall_torque no_load_speed" = 12 V, 4 N m,
             15 rad/s, so K = 0.8 V s/rad and R = 2.4 Ohm. input="ff" takes a torque command [N m];
             the driver compensates back-EMF (v = R/K tau + K w) until it hits Vmax = 12 V, so the
             torque available falls linearly with speed, tau <= 4 (1 - w / 15), and w <= 15 rad/s
             is a physical limit. saturation sets forcerange = +-4 N m. -->
        <dcmotor input="ff" nominal="12 4 15" controller="0 0 0 0 0 12" saturation="4 0 0"
                 ctrlrange="-4 4"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" pos="0 0 0.08193" childclass="mms">
      <freejoint name="root"/>
      <!-- chassis mass 12 kg; its inertial sits 4 * 0.5 kg * 0.02 m / 12 kg above the origin so
           that the four wheels (0.5 kg each, centres 0.02 m below the origin) put the total COM
           at the origin. Inertia of a 0.32 x 0.17 x 0.08 m box (assumed). -->
      <inertial pos="0 0 0.0033333333333333335" mass="12" diaginertia="0.0353 0.1088 0.1313"/>
      <geom name="chassis_box" type="box" size="0.16 0.085 0.04" mass="0" contype="2"
            conaffinity="1" rgba="0.8 0.4 0.1 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <body name="fl_wheel" pos="0.075 0.125 -0.02">
        <joint name="fl_spin" class="wheel"/>
        <geom name="fl_tyre" class="wheel_contact"/>
        <geom name="fl_rim" class="wheel_visual"/>
        <site name="fl_centre" size="0.005"/>
      </body>
      <body name="rl_wheel" pos="-0.075 0.125 -0.02">
        <joint name="rl_spin" class="wheel"/>
        <geom name="rl_tyre" class="wheel_contact"/>
        <geom name="rl_rim" class="wheel_visual"/>
        <site name="rl_centre" size="0.005"/>
      </body>
      <body name="rr_wheel" pos="-0.075 -0.125 -0.02">
        <joint name="rr_spin" class="wheel"/>
        <geom name="rr_tyre" class="wheel_contact"/>
        <geom name="rr_rim" class="wheel_visual"/>
        <site name="rr_centre" size="0.005"/>
      </body>
      <body name="fr_wheel" pos="0.075 -0.125 -0.02">
        <joint name="fr_spin" class="wheel"/>
        <geom name="fr_tyre" class="wheel_contact"/>
        <geom name="fr_rim" class="wheel_visual"/>
        <site name="fr_centre" size="0.005"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <dcmotor name="fl_motor" joint="fl_spin" class="motor"/>
    <dcmotor name="rl_motor" joint="rl_spin" class="motor"/>
    <dcmotor name="rr_motor" joint="rr_spin" class="motor"/>
    <dcmotor name="fr_motor" joint="fr_spin" class="motor"/>
  </actuator>

  <sensor>
    <!-- Read-outs only: sensors never act on the dynamics (the state stays bit-identical with or
         without them, tested). Each wheel's contact force: the net force of all contacts of its
         tyre geom, world frame (reduce="netforce"); on a flat floor its -z component is the
         wheel's normal force N_i [N]. Batched plants read N_i from sensordata, since
         mujoco.batch does not expose the contact list. -->
    <contact name="fl_contact" geom1="fl_tyre" data="force" reduce="netforce" num="1"/>
    <contact name="rl_contact" geom1="rl_tyre" data="force" reduce="netforce" num="1"/>
    <contact name="rr_contact" geom1="rr_tyre" data="force" reduce="netforce" num="1"/>
    <contact name="fr_contact" geom1="fr_tyre" data="force" reduce="netforce" num="1"/>
    <!-- An IMU at the COM, as a real robot carries one: body-frame angular velocity [rad/s] and
         proper acceleration [m/s^2] (gravity included, as an accelerometer measures it). -->
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
  </sensor>

  <keyframe>
    <!-- at rest on the floor of scene.xml: chassis height 0.08193 m is the settled height (the
         tyres sink 0.57 mm into the soft contact); wheel spin angles 0. -->
    <key name="home" qpos="0 0 0.08193 1 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
