<!-- Test fixture: models/mms/scene.xml as of commit a3c3613, before the model folder took up
     MuJoCo Menagerie conventions; it includes that commit's mms.xml (mms_before_menagerie.xml).
     tests/test_model.py checks that the shipped model's physics is bit-identical to this one. -->
<mujoco model="mms scene">
  <include file="mms_before_menagerie.xml"/>

  <statistic center="0 0 0.1" extent="1.0"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
             width="512" height="512" mark="edge" markrgb="0.8 0.8 0.8"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <!-- floor friction 1.0; the wheels' priority makes each wheel's own mu_i win in contacts. -->
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" friction="1 0.005 0.0001"
          contype="1" conaffinity="2"/>
  </worldbody>
</mujoco>
