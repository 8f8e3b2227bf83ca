<!-- The clinic world of the HDCA couriers: the geometry of a 3 x 5 grid of 2 m hallways
     (intersection I{r}{c} at x = 6c, y = 12 - 6r; row 0 north, column 0 west) around 8
     blocks of 4 m, one hallway closed (between I11 and I12: a wall block joins block_01 and
     block_11), 2 hallway obstacles and 7 target sites. SI units (m, rad, s). What the
     geometry means is in the manifest clinic.world.toml; hdca_mj/suite/world.py adds the
     couriers (courier.xml). -->
<mujoco model="clinic">
  <compiler angle="radian" autolimits="true"/>

  <!-- elliptic cones, impratio 10: wheels that do not slip sideways (pyramidal cones let a
       courier drift by ~0.1 rad when it starts) -->
  <option timestep="0.005" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <!-- the free camera (the viewer's, the pixels wrapper's and Shimmy's default) looks at the
       clinic centre from a distance of 1.5 extents: the whole clinic is in view -->
  <statistic center="12 4 0" extent="20"/>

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
    <light name="sun" pos="12 6 30" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
    <!-- orthographic: fovy is the visible height in m; the clinic with its walls is 26.4 m
         wide and the videos' map is square, so fovy 27 shows x in [-1.5, 25.5] (and y in
         [-7.5, 19.5]: the clinic with a margin above and below) -->
    <camera name="top" mode="fixed" pos="12 6 30" xyaxes="1 0 0 0 1 0" projection="orthographic" fovy="27"/>
    <!-- the floor covers x in [-1.5, 25.5], y in [-1.5, 13.5], under the walls -->
    <geom name="floor" type="plane" pos="12 6 0" size="13.5 7.5 1" material="floor" contype="1" conaffinity="1" condim="3"/>

    <!-- blocks: block_{r}{c} centred at (6c + 3, 9 - 6r) -->
    <geom name="block_00" class="block" pos="3 9 0.5"/>
    <geom name="block_01" class="block" pos="9 9 0.5"/>
    <geom name="block_02" class="block" pos="15 9 0.5"/>
    <geom name="block_03" class="block" pos="21 9 0.5"/>
    <geom name="block_10" class="block" pos="3 3 0.5"/>
    <geom name="block_11" class="block" pos="9 3 0.5"/>
    <geom name="block_12" class="block" pos="15 3 0.5"/>
    <geom name="block_13" class="block" pos="21 3 0.5"/>
    <!-- the closed hallway between I11 (6, 6) and I12 (12, 6): a block across it -->
    <geom name="block_closed" class="block" pos="9 6 0.5" size="2.0 1.0 0.5"/>

    <!-- outer walls, 0.2 thick, inner faces at x = -1 and 25, y = -1 and 13 -->
    <geom name="wall_north" class="wall" pos="12 13.1 0.5" size="13.2 0.1 0.5"/>
    <geom name="wall_south" class="wall" pos="12 -1.1 0.5" size="13.2 0.1 0.5"/>
    <geom name="wall_east" class="wall" pos="25.1 6 0.5" size="0.1 7.2 0.5"/>
    <geom name="wall_west" class="wall" pos="-1.1 6 0.5" size="0.1 7.2 0.5"/>

    <!-- hallway obstacles, flush against one side: a 1.6 m passage remains -->
    <geom name="obstacle_0" class="obstacle" pos="3.0 5.2 0.3"/>
    <geom name="obstacle_1" class="obstacle" pos="17.2 8.0 0.3"/>

    <!-- targets: white squares on the face of a block or wall; each site on its face, 1.0 m
         from its approach point on the hallway centre line -->
    <site name="target_lab" class="target" pos="23.0 9.0 0.25" size="0.2 0.25 0.25"/>
    <site name="target_pharmacy" class="target" pos="3.0 11.0 0.25" size="0.25 0.2 0.25"/>
    <site name="target_storeroom_west" class="target" pos="-1.0 3.0 0.25" size="0.2 0.25 0.25"/>
    <site name="target_storeroom_east" class="target" pos="21.0 1.0 0.25" size="0.25 0.2 0.25"/>
    <site name="target_kitchen" class="target" pos="13.0 9.0 0.25" size="0.2 0.25 0.25"/>
    <site name="target_cafe" class="target" pos="9.0 1.0 0.25" size="0.25 0.2 0.25"/>
    <site name="target_records" class="target" pos="15.0 11.0 0.25" size="0.25 0.2 0.25"/>
  </worldbody>
</mujoco>
