<!-- The courier template: hdca_mj/suite/world.py adds one courier per robot asked for to a
     world's MJCF (its defaults and materials once, then per courier k: the body, with
     COURIER replaced by courier{k}, k + 1 identity pips on its mast, its contact excludes,
     actuators and sensors, and one proximity sensor per target of the world's manifest).
     SI units (m, rad, s). Body origin on the wheel axle, x forward, y left. -->
<mujoco model="courier">
  <default>
    <default class="courier">
      <!-- couriers touch the office (contype 1 geoms) and each other (contype 2 against
           conaffinity 2); a courier's own bodies are excluded pairwise below -->
      <geom contype="2" conaffinity="3"/>
      <default class="chassis">
        <geom type="cylinder" size="0.18 0.02" mass="3.0"/>
      </default>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0" damping="0.001" armature="0.0005"/>
        <!-- a sphere touches the floor at one point: no scrub when turning, one contact -->
        <geom type="sphere" size="0.06" mass="0.2" friction="1 0.005 0.0001" condim="3" material="wheel"/>
      </default>
      <default class="caster">
        <geom type="sphere" size="0.025" mass="0.05" friction="0 0 0" condim="1" priority="1" material="caster"/>
      </default>
      <default class="ballast">
        <!-- the battery puts the centre of mass behind the axle, over the rear caster side -->
        <geom type="box" size="0.05 0.08 0.012" mass="5.0" contype="0" conaffinity="0" material="wheel"/>
      </default>
      <default class="marker">
        <!-- visual only: identity markers seen from the top camera -->
        <geom contype="0" conaffinity="0" mass="0" group="1"/>
      </default>
      <default class="wheel_motor">
        <velocity kv="10" ctrlrange="-30 30" forcerange="-1.5 1.5"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="wheel" rgba="0.12 0.12 0.12 1"/>
    <material name="caster" rgba="0.5 0.5 0.5 1"/>
    <material name="pip" rgba="1 1 1 1" emission="0.6"/>
    <material name="courier0" rgba="0.85 0.1 0.1 1"/>
    <material name="courier1" rgba="0.1 0.25 0.9 1"/>
    <material name="courier2" rgba="0.1 0.7 0.15 1"/>
  </asset>

  <worldbody>
    <!-- it stands on its wheels and the rear caster; the front bumper (5 mm up) only stops it
         tipping forward. The pips (mast top, group 1) are added after the mast. -->
    <body name="COURIER" childclass="courier" pos="0 0 0.06">
      <freejoint name="COURIER_root"/>
      <!-- fixed in the body: both turn with the courier (track: behind and above; ego: on the
           mast, looking ahead and 15 degrees down) -->
      <camera name="COURIER_track" mode="fixed" pos="-1.6 0 1.4" xyaxes="0 -1 0 0.5 0 0.866" fovy="70"/>
      <camera name="COURIER_ego" mode="fixed" pos="0.02 0 0.62" xyaxes="0 -1 0 0.259 0 0.966" fovy="80"/>
      <geom name="COURIER_chassis" class="chassis" pos="0 0 0.05" material="COURIER"/>
      <geom name="COURIER_battery" class="ballast" pos="-0.07 0 0.015"/>
      <geom name="COURIER_caster" class="caster" pos="-0.13 0 -0.035"/>
      <geom name="COURIER_bumper" class="caster" pos="0.13 0 -0.03"/>
      <site name="COURIER_center" pos="0 0 0.05" size="0.01" rgba="1 1 1 0"/>
      <geom name="COURIER_nose" class="marker" type="box" pos="0.13 0 0.075" size="0.04 0.025 0.006" material="pip"/>
      <geom name="COURIER_halo" class="marker" type="cylinder" pos="0 0 0.072" size="0.32 0.002" material="COURIER"/>
      <geom name="COURIER_mast" class="marker" type="cylinder" pos="-0.05 0 0.3" size="0.012 0.23" material="wheel"/>
      <body name="COURIER_left_wheel" pos="0 0.15 0">
        <joint name="COURIER_left_wheel" class="wheel"/>
        <geom name="COURIER_left_wheel" class="wheel"/>
      </body>
      <body name="COURIER_right_wheel" pos="0 -0.15 0">
        <joint name="COURIER_right_wheel" class="wheel"/>
        <geom name="COURIER_right_wheel" class="wheel"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude name="COURIER_chassis_left_wheel" body1="COURIER" body2="COURIER_left_wheel"/>
    <exclude name="COURIER_chassis_right_wheel" body1="COURIER" body2="COURIER_right_wheel"/>
    <exclude name="COURIER_wheels" body1="COURIER_left_wheel" body2="COURIER_right_wheel"/>
  </contact>

  <actuator>
    <velocity name="COURIER_left" class="wheel_motor" joint="COURIER_left_wheel"/>
    <velocity name="COURIER_right" class="wheel_motor" joint="COURIER_right_wheel"/>
  </actuator>

  <sensor>
    <framepos name="COURIER_pos" objtype="site" objname="COURIER_center"/>
    <framequat name="COURIER_quat" objtype="site" objname="COURIER_center"/>
    <jointvel name="COURIER_left_speed" joint="COURIER_left_wheel"/>
    <jointvel name="COURIER_right_speed" joint="COURIER_right_wheel"/>
  </sensor>
</mujoco>
