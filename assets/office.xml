<!-- The office world of the HDCA couriers: a 4x4 grid of hallways around 9 office blocks,
     5 errand targets, 3 hallway obstacles and up to 3 differential-drive couriers.
     SI units (m, rad, s). Intersection I{r}{c} is at x = 6c, y = 18 - 6r; hallways are 2 m
     wide, office blocks 4 m long. hdca_mj/suite/office.py removes couriers k >= n_robots. -->
<mujoco model="office">
  <compiler angle="radian" autolimits="true"/>

  <!-- elliptic cones, impratio 10: wheels that do not slip sideways (pyramidal cones let a
       courier drift by ~0.1 rad when it starts) -->
  <option timestep="0.005" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <!-- the free camera (the viewer's, the pixels wrapper's and Shimmy's default) looks at the
       office centre from a distance of 1.5 extents: the whole office is in view -->
  <statistic center="9 7 0" extent="16"/>

  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="1280" offheight="960" azimuth="90" elevation="-55"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.05 0.05 0.05"/>
    <map znear="0.01" zfar="200"/>
  </visual>

  <default>
    <default class="office">
      <geom type="box" contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001"/>
      <default class="block">
        <geom size="2.0 2.0 0.5" material="block"/>
      </default>
      <default class="wall">
        <geom material="wall"/>
      </default>
      <default class="obstacle">
        <geom size="0.2 0.2 0.3" material="obstacle"/>
      </default>
      <default class="target">
        <site type="box" material="target" group="0"/>
      </default>
    </default>
    <default class="courier">
      <!-- couriers touch the office (contype 1 geoms) but never each other -->
      <geom contype="2" conaffinity="1"/>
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
    <texture name="floor" type="2d" builtin="checker" rgb1="0.62 0.60 0.56" rgb2="0.58 0.56 0.52" width="300" height="300"/>
    <material name="floor" texture="floor" texrepeat="20 20" reflectance="0"/>
    <material name="block" rgba="0.72 0.62 0.46 1" specular="0"/>
    <material name="wall" rgba="0.35 0.38 0.45 1"/>
    <material name="obstacle" rgba="0.02 0.02 0.02 1"/>
    <material name="target" rgba="1 1 1 1" emission="1"/>
    <material name="wheel" rgba="0.12 0.12 0.12 1"/>
    <material name="caster" rgba="0.5 0.5 0.5 1"/>
    <material name="pip" rgba="1 1 1 1" emission="0.6"/>
    <material name="courier0" rgba="0.85 0.1 0.1 1"/>
    <material name="courier1" rgba="0.1 0.25 0.9 1"/>
    <material name="courier2" rgba="0.1 0.7 0.15 1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="9 9 30" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
    <!-- orthographic: fovy is the visible height in m, y in [-1.5, 19.5] (wider in x), so the
         whole office with its walls (outer faces at x, y = -1.2 and 19.2) is in view -->
    <camera name="top" mode="fixed" pos="9 9 30" xyaxes="1 0 0 0 1 0" projection="orthographic" fovy="21.0"/>
    <!-- the floor covers x, y in [-1.5, 19.5], under the walls -->
    <geom name="floor" type="plane" pos="9 9 0" size="10.5 10.5 1" material="floor" contype="1" conaffinity="1" condim="3"/>

    <!-- office blocks: block_{r}{c} centred at (6c + 3, 15 - 6r) -->
    <geom name="block_00" class="block" pos="3 15 0.5"/>
    <geom name="block_01" class="block" pos="9 15 0.5"/>
    <geom name="block_02" class="block" pos="15 15 0.5"/>
    <geom name="block_10" class="block" pos="3 9 0.5"/>
    <geom name="block_11" class="block" pos="9 9 0.5"/>
    <geom name="block_12" class="block" pos="15 9 0.5"/>
    <geom name="block_20" class="block" pos="3 3 0.5"/>
    <geom name="block_21" class="block" pos="9 3 0.5"/>
    <geom name="block_22" class="block" pos="15 3 0.5"/>

    <!-- outer walls, 0.2 thick, inner faces at x, y = -1 and 19 -->
    <geom name="wall_north" class="wall" pos="9 19.1 0.5" size="10.2 0.1 0.5"/>
    <geom name="wall_south" class="wall" pos="9 -1.1 0.5" size="10.2 0.1 0.5"/>
    <geom name="wall_east" class="wall" pos="19.1 9 0.5" size="0.1 10.2 0.5"/>
    <geom name="wall_west" class="wall" pos="-1.1 9 0.5" size="0.1 10.2 0.5"/>

    <!-- hallway obstacles, flush against one side: a 1.6 m passage remains -->
    <geom name="obstacle_0" class="obstacle" pos="9.0 6.8 0.3"/>
    <geom name="obstacle_1" class="obstacle" pos="11.2 15.0 0.3"/>
    <geom name="obstacle_2" class="obstacle" pos="9.0 -0.8 0.3"/>

    <!-- errand targets: white squares (0.5 x 0.5 m) flat on the face of a block or, for the
         supply cabinet, of the west wall; the site position is on the face, 1.0 m from the
         approach point on the hallway centre line. Each is 0.4 m thick, half inside the block
         or wall, so the top camera sees a 0.2 m x 0.5 m white strip in front of the face. -->
    <site name="target_mail_room" class="target" pos="17.0 3.0 0.25" size="0.2 0.25 0.25"/>
    <site name="target_payroll" class="target" pos="3.0 11.0 0.25" size="0.25 0.2 0.25"/>
    <site name="target_supply_cabinet" class="target" pos="-1.0 8.0 0.25" size="0.2 0.25 0.25"/>
    <site name="target_admin_office" class="target" pos="1.0 10.0 0.25" size="0.2 0.25 0.25"/>
    <site name="target_child_pickup" class="target" pos="15.0 17.0 0.25" size="0.25 0.2 0.25"/>

    <!-- courier 0: body origin on the wheel axle, x forward, y left; it stands on its wheels
         and the rear caster; the front bumper (5 mm up) only stops it tipping forward -->
    <body name="courier0" childclass="courier" pos="0.0 18.0 0.06">
      <freejoint name="courier0_root"/>
      <!-- fixed in the body: both turn with the courier (track: behind and above; ego: on the
           mast, looking ahead and 15 degrees down) -->
      <camera name="courier0_track" mode="fixed" pos="-1.6 0 1.4" xyaxes="0 -1 0 0.5 0 0.866" fovy="70"/>
      <camera name="courier0_ego" mode="fixed" pos="0.02 0 0.62" xyaxes="0 -1 0 0.259 0 0.966" fovy="80"/>
      <geom name="courier0_chassis" class="chassis" pos="0 0 0.05" material="courier0"/>
      <geom name="courier0_battery" class="ballast" pos="-0.07 0 0.015"/>
      <geom name="courier0_caster" class="caster" pos="-0.13 0 -0.035"/>
      <geom name="courier0_bumper" class="caster" pos="0.13 0 -0.03"/>
      <site name="courier0_center" pos="0 0 0.05" size="0.01" rgba="1 1 1 0"/>
      <geom name="courier0_nose" class="marker" type="box" pos="0.13 0 0.075" size="0.04 0.025 0.006" material="pip"/>
      <geom name="courier0_halo" class="marker" type="cylinder" pos="0 0 0.072" size="0.32 0.002" material="courier0"/>
      <geom name="courier0_mast" class="marker" type="cylinder" pos="-0.05 0 0.3" size="0.012 0.23" material="wheel"/>
      <geom name="courier0_pip1" class="marker" type="cylinder" pos="-0.05 0.00 0.54" size="0.07 0.01" material="pip"/>
      <body name="courier0_left_wheel" pos="0 0.15 0">
        <joint name="courier0_left_wheel" class="wheel"/>
        <geom name="courier0_left_wheel" class="wheel"/>
      </body>
      <body name="courier0_right_wheel" pos="0 -0.15 0">
        <joint name="courier0_right_wheel" class="wheel"/>
        <geom name="courier0_right_wheel" class="wheel"/>
      </body>
    </body>

    <!-- courier 1: body origin on the wheel axle, x forward, y left; it stands on its wheels
         and the rear caster; the front bumper (5 mm up) only stops it tipping forward -->
    <body name="courier1" childclass="courier" pos="0.0 17.5 0.06">
      <freejoint name="courier1_root"/>
      <!-- fixed in the body: both turn with the courier (track: behind and above; ego: on the
           mast, looking ahead and 15 degrees down) -->
      <camera name="courier1_track" mode="fixed" pos="-1.6 0 1.4" xyaxes="0 -1 0 0.5 0 0.866" fovy="70"/>
      <camera name="courier1_ego" mode="fixed" pos="0.02 0 0.62" xyaxes="0 -1 0 0.259 0 0.966" fovy="80"/>
      <geom name="courier1_chassis" class="chassis" pos="0 0 0.05" material="courier1"/>
      <geom name="courier1_battery" class="ballast" pos="-0.07 0 0.015"/>
      <geom name="courier1_caster" class="caster" pos="-0.13 0 -0.035"/>
      <geom name="courier1_bumper" class="caster" pos="0.13 0 -0.03"/>
      <site name="courier1_center" pos="0 0 0.05" size="0.01" rgba="1 1 1 0"/>
      <geom name="courier1_nose" class="marker" type="box" pos="0.13 0 0.075" size="0.04 0.025 0.006" material="pip"/>
      <geom name="courier1_halo" class="marker" type="cylinder" pos="0 0 0.072" size="0.32 0.002" material="courier1"/>
      <geom name="courier1_mast" class="marker" type="cylinder" pos="-0.05 0 0.3" size="0.012 0.23" material="wheel"/>
      <geom name="courier1_pip1" class="marker" type="cylinder" pos="-0.05 -0.08 0.54" size="0.07 0.01" material="pip"/>
      <geom name="courier1_pip2" class="marker" type="cylinder" pos="-0.05 0.08 0.54" size="0.07 0.01" material="pip"/>
      <body name="courier1_left_wheel" pos="0 0.15 0">
        <joint name="courier1_left_wheel" class="wheel"/>
        <geom name="courier1_left_wheel" class="wheel"/>
      </body>
      <body name="courier1_right_wheel" pos="0 -0.15 0">
        <joint name="courier1_right_wheel" class="wheel"/>
        <geom name="courier1_right_wheel" class="wheel"/>
      </body>
    </body>

    <!-- courier 2: body origin on the wheel axle, x forward, y left; it stands on its wheels
         and the rear caster; the front bumper (5 mm up) only stops it tipping forward -->
    <body name="courier2" childclass="courier" pos="0.0 17.0 0.06">
      <freejoint name="courier2_root"/>
      <!-- fixed in the body: both turn with the courier (track: behind and above; ego: on the
           mast, looking ahead and 15 degrees down) -->
      <camera name="courier2_track" mode="fixed" pos="-1.6 0 1.4" xyaxes="0 -1 0 0.5 0 0.866" fovy="70"/>
      <camera name="courier2_ego" mode="fixed" pos="0.02 0 0.62" xyaxes="0 -1 0 0.259 0 0.966" fovy="80"/>
      <geom name="courier2_chassis" class="chassis" pos="0 0 0.05" material="courier2"/>
      <geom name="courier2_battery" class="ballast" pos="-0.07 0 0.015"/>
      <geom name="courier2_caster" class="caster" pos="-0.13 0 -0.035"/>
      <geom name="courier2_bumper" class="caster" pos="0.13 0 -0.03"/>
      <site name="courier2_center" pos="0 0 0.05" size="0.01" rgba="1 1 1 0"/>
      <geom name="courier2_nose" class="marker" type="box" pos="0.13 0 0.075" size="0.04 0.025 0.006" material="pip"/>
      <geom name="courier2_halo" class="marker" type="cylinder" pos="0 0 0.072" size="0.32 0.002" material="courier2"/>
      <geom name="courier2_mast" class="marker" type="cylinder" pos="-0.05 0 0.3" size="0.012 0.23" material="wheel"/>
      <geom name="courier2_pip1" class="marker" type="cylinder" pos="-0.05 -0.16 0.54" size="0.07 0.01" material="pip"/>
      <geom name="courier2_pip2" class="marker" type="cylinder" pos="-0.05 0.00 0.54" size="0.07 0.01" material="pip"/>
      <geom name="courier2_pip3" class="marker" type="cylinder" pos="-0.05 0.16 0.54" size="0.07 0.01" material="pip"/>
      <body name="courier2_left_wheel" pos="0 0.15 0">
        <joint name="courier2_left_wheel" class="wheel"/>
        <geom name="courier2_left_wheel" class="wheel"/>
      </body>
      <body name="courier2_right_wheel" pos="0 -0.15 0">
        <joint name="courier2_right_wheel" class="wheel"/>
        <geom name="courier2_right_wheel" class="wheel"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude name="courier0_chassis_left_wheel" body1="courier0" body2="courier0_left_wheel"/>
    <exclude name="courier0_chassis_right_wheel" body1="courier0" body2="courier0_right_wheel"/>
    <exclude name="courier1_chassis_left_wheel" body1="courier1" body2="courier1_left_wheel"/>
    <exclude name="courier1_chassis_right_wheel" body1="courier1" body2="courier1_right_wheel"/>
    <exclude name="courier2_chassis_left_wheel" body1="courier2" body2="courier2_left_wheel"/>
    <exclude name="courier2_chassis_right_wheel" body1="courier2" body2="courier2_right_wheel"/>
  </contact>

  <actuator>
    <velocity name="courier0_left" class="wheel_motor" joint="courier0_left_wheel"/>
    <velocity name="courier0_right" class="wheel_motor" joint="courier0_right_wheel"/>
    <velocity name="courier1_left" class="wheel_motor" joint="courier1_left_wheel"/>
    <velocity name="courier1_right" class="wheel_motor" joint="courier1_right_wheel"/>
    <velocity name="courier2_left" class="wheel_motor" joint="courier2_left_wheel"/>
    <velocity name="courier2_right" class="wheel_motor" joint="courier2_right_wheel"/>
  </actuator>

  <sensor>
    <framepos name="courier0_pos" objtype="site" objname="courier0_center"/>
    <framequat name="courier0_quat" objtype="site" objname="courier0_center"/>
    <jointvel name="courier0_left_speed" joint="courier0_left_wheel"/>
    <jointvel name="courier0_right_speed" joint="courier0_right_wheel"/>
    <framepos name="courier0_to_mail_room" objtype="site" objname="target_mail_room" reftype="site" refname="courier0_center"/>
    <framepos name="courier0_to_payroll" objtype="site" objname="target_payroll" reftype="site" refname="courier0_center"/>
    <framepos name="courier0_to_supply_cabinet" objtype="site" objname="target_supply_cabinet" reftype="site" refname="courier0_center"/>
    <framepos name="courier0_to_admin_office" objtype="site" objname="target_admin_office" reftype="site" refname="courier0_center"/>
    <framepos name="courier0_to_child_pickup" objtype="site" objname="target_child_pickup" reftype="site" refname="courier0_center"/>
    <framepos name="courier1_pos" objtype="site" objname="courier1_center"/>
    <framequat name="courier1_quat" objtype="site" objname="courier1_center"/>
    <jointvel name="courier1_left_speed" joint="courier1_left_wheel"/>
    <jointvel name="courier1_right_speed" joint="courier1_right_wheel"/>
    <framepos name="courier1_to_mail_room" objtype="site" objname="target_mail_room" reftype="site" refname="courier1_center"/>
    <framepos name="courier1_to_payroll" objtype="site" objname="target_payroll" reftype="site" refname="courier1_center"/>
    <framepos name="courier1_to_supply_cabinet" objtype="site" objname="target_supply_cabinet" reftype="site" refname="courier1_center"/>
    <framepos name="courier1_to_admin_office" objtype="site" objname="target_admin_office" reftype="site" refname="courier1_center"/>
    <framepos name="courier1_to_child_pickup" objtype="site" objname="target_child_pickup" reftype="site" refname="courier1_center"/>
    <framepos name="courier2_pos" objtype="site" objname="courier2_center"/>
    <framequat name="courier2_quat" objtype="site" objname="courier2_center"/>
    <jointvel name="courier2_left_speed" joint="courier2_left_wheel"/>
    <jointvel name="courier2_right_speed" joint="courier2_right_wheel"/>
    <framepos name="courier2_to_mail_room" objtype="site" objname="target_mail_room" reftype="site" refname="courier2_center"/>
    <framepos name="courier2_to_payroll" objtype="site" objname="target_payroll" reftype="site" refname="courier2_center"/>
    <framepos name="courier2_to_supply_cabinet" objtype="site" objname="target_supply_cabinet" reftype="site" refname="courier2_center"/>
    <framepos name="courier2_to_admin_office" objtype="site" objname="target_admin_office" reftype="site" refname="courier2_center"/>
    <framepos name="courier2_to_child_pickup" objtype="site" objname="target_child_pickup" reftype="site" refname="courier2_center"/>
  </sensor>
</mujoco>
