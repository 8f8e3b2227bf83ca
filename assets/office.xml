<!-- The office world of the HDCA couriers: the geometry of a 4x4 grid of hallways around 9
     office blocks, 5 errand target sites and 3 hallway obstacles. SI units (m, rad, s).
     Intersection I{r}{c} is at x = 6c, y = 18 - 6r; hallways are 2 m wide, office blocks
     4 m long. What the geometry means (intersections, hallways, targets, errands) is in the
     manifest office.world.toml; hdca_mj/suite/world.py adds the couriers (courier.xml). -->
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
  </default>

  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.62 0.60 0.56" rgb2="0.58 0.56 0.52" width="300" height="300"/>
    <material name="floor" texture="floor" texrepeat="20 20" reflectance="0"/>
    <material name="block" rgba="0.72 0.62 0.46 1" specular="0"/>
    <material name="wall" rgba="0.35 0.38 0.45 1"/>
    <material name="obstacle" rgba="0.02 0.02 0.02 1"/>
    <material name="target" rgba="1 1 1 1" emission="1"/>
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
  </worldbody>

</mujoco>
