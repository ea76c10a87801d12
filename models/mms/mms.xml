<!--
  MMS: four-wheel skid-steering mobile robot (SSMR) of "Trajectory Tracking of Underactuated
  Skid-Steering Robot". The robot alone; models/mms/scene.xml adds the floor, light and skybox.
  Laid out as the models of MuJoCo Menagerie: default classes visual and collision, materials
  under <asset>, an explicit <inertial> in every body. Changes: CHANGELOG.md.

  Frames: the chassis body origin is the centre of mass (COM) of the whole robot; x forward, y left,
  z up. Wheels in the paper's order: 1 fl (+a, +c), 2 rl (-b, +c), 3 rr (-b, -c), 4 fr (+a, -c),
  a = b = 0.075 m, c = 0.125 m, r = 0.0625 m. Every number that Python uses (a, b, c, r, masses,
  motor limits, friction, time step) is read from the compiled model; see models/mms/README.md for
  the parameter table, its sources, and the measurements behind the tyre model.

  Each wheel: chassis -> <wheel>_wheel (hinge about body y: the spin, driven by a DC motor). The
  contact geom is a sphere of the wheel radius (one point contact right below the wheel centre, as
  in the paper's model); the cylinder is visual only. The tyre's compliance is the soft contact
  (solref/solimp of class tyre), see README.md.
-->
<mujoco model="mms">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="1"/>

  <default>
    <default class="mms">
      <!-- Geoms are drawn (visual) or collide (collision), never both. Every mass and inertia is
           an explicit <inertial> of its body, so no geom has a mass. -->
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0"/>
        <default class="rim">
          <!-- The wheel as drawn: a cylinder about the spin axis (y), of the tyre's radius r and
               0.04 m wide. r itself is read from the tyre sphere. -->
          <geom type="cylinder" size="0.0625 0.02" zaxis="0 1 0" material="tyre"/>
        </default>
      </default>
      <default class="collision">
        <!-- Contact bits: two geoms may touch when (contype1 & conaffinity2) or
             (contype2 & conaffinity1) is nonzero. The robot's collision geoms are contype 2,
             conaffinity 1; the floor (scene.xml) is contype 1, conaffinity 2. Robot - floor:
             2 & 2 != 0, they touch. Robot - robot: 2 & 1 = 0 both ways, so the tyre spheres,
             which overlap the chassis box, never touch it or each other. Robot - a MuJoCo default
             geom (contype = conaffinity = 1): 1 & 1 != 0, they touch. Visual geoms have 0 and 0
             and touch nothing. -->
        <geom group="3" contype="2" conaffinity="1" material="collision"/>
        <default class="tyre">
          <!-- priority 1: the wheel's own friction mu_i wins over the floor's in every contact.
               condim 3: point contact with Coulomb sliding friction (the paper's model).
               The tyre: soft contact, solref 10 ms / critical damping, and solimp whose
               impedance rises from 0.1 at first touch to 0.95 at 1 mm of penetration. A stiff
               contact (solimp 0.9 ..) makes the sliding wheels hop while skid-turning (N_i = 0 in
               ~40 % of steps); this one keeps N_i > 1 N in every step measured (README.md). -->
          <geom type="sphere" size="0.0625" priority="1" condim="3" friction="0.7 0.005 0.0001"
                solref="0.01 1" solimp="0.1 0.95 0.001"/>
        </default>
      </default>
      <default class="wheel">
        <!-- wheel spin: reflected rotor inertia of the gear motor as armature (assumed). -->
        <joint type="hinge" axis="0 1 0" armature="0.002" damping="0" frictionloss="0"/>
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

  <asset>
    <material name="chassis" rgba="0.8 0.4 0.1 1"/>
    <material name="tyre" rgba="0.1 0.1 0.1 1"/>
    <!-- collision geoms (group 3, hidden by default), translucent where a viewer shows them -->
    <material name="collision" rgba="0.2 0.2 0.2 0.3"/>
  </asset>

  <worldbody>
    <!-- pos z: the settled height [m] of the chassis origin on the floor of scene.xml, measured:
         the tyres (r = 0.0625 m, centres 0.02 m below the origin) sink 0.57 mm into the soft
         contact at rest, 0.0625 + 0.02 - 0.00057 = 0.08193. The keyframe home is this pose
         (qpos0). Re-measure after any change to the tyre or the masses
         (tests/test_model.py::test_home_is_qpos0_and_at_rest). -->
    <body name="chassis" pos="0 0 0.08193" childclass="mms">
      <freejoint name="root"/>
      <!-- chassis mass 12 kg; its COM sits 4 * 0.5 kg * 0.02 m / 12 kg = 1/300 m above the
           origin (written as the double nearest to 1/300) so that the four wheels (0.5 kg each,
           centres 0.02 m below the origin) put the total COM at the origin. Inertia (assumed):
           a solid box of 12 kg, 0.32 x 0.17 x 0.08 m (the chassis box below), e.g.
           I_xx = 12 kg (0.17^2 + 0.08^2) m^2 / 12 = 0.0353 kg m^2. -->
      <inertial pos="0 0 0.0033333333333333335" mass="12" diaginertia="0.0353 0.1088 0.1313"/>
      <geom name="chassis_collision" class="collision" type="box" size="0.16 0.085 0.04"/>
      <geom name="chassis_box" class="visual" type="box" size="0.16 0.085 0.04"
            material="chassis"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <!-- each wheel: 0.5 kg, a solid sphere of radius r about its centre,
           2/5 m r^2 = 0.4 * 0.5 * 0.0625^2 = 0.00078125 kg m^2 about every axis (assumed). -->
      <body name="fl_wheel" pos="0.075 0.125 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00078125 0.00078125 0.00078125"/>
        <joint name="fl_spin" class="wheel"/>
        <geom name="fl_tyre" class="tyre"/>
        <geom name="fl_rim" class="rim"/>
        <site name="fl_centre" size="0.005"/>
      </body>
      <body name="rl_wheel" pos="-0.075 0.125 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00078125 0.00078125 0.00078125"/>
        <joint name="rl_spin" class="wheel"/>
        <geom name="rl_tyre" class="tyre"/>
        <geom name="rl_rim" class="rim"/>
        <site name="rl_centre" size="0.005"/>
      </body>
      <body name="rr_wheel" pos="-0.075 -0.125 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00078125 0.00078125 0.00078125"/>
        <joint name="rr_spin" class="wheel"/>
        <geom name="rr_tyre" class="tyre"/>
        <geom name="rr_rim" class="rim"/>
        <site name="rr_centre" size="0.005"/>
      </body>
      <body name="fr_wheel" pos="0.075 -0.125 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00078125 0.00078125 0.00078125"/>
        <joint name="fr_spin" class="wheel"/>
        <geom name="fr_tyre" class="tyre"/>
        <geom name="fr_rim" class="rim"/>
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
    <!-- at rest on the floor of scene.xml, wheel spin angles 0. No qpos given: MuJoCo takes the
         model's reference pose qpos0, the chassis at its body pos (the settled height). -->
    <key name="home"/>
  </keyframe>
</mujoco>
