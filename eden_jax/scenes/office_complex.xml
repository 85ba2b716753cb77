<mujoco model="office_complex">
  <!-- Written by eden_jax/scenes/generate_office.py; see scenes/README.md for the conventions. -->
  <option timestep="0.05"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset>
    <!-- mjx.ray needs at least one material in the model. -->
    <material name="wall" rgba="0.75 0.72 0.65 1"/>
    <material name="floor" rgba="0.35 0.35 0.38 1"/>
    <material name="goal" rgba="0.1 0.2 0.9 1"/>
  </asset>
  <worldbody>
    <light pos="7 5 8" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" group="0" material="floor" contype="0" conaffinity="0" pos="7 5 0" size="7 5 0.1"/>
    <geom name="ceiling" type="box" group="4" rgba="0.9 0.9 0.9 1" contype="0" conaffinity="0" pos="7 5 2.01" size="7 5 0.01"/>
    <geom name="wall_south" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="7 -0.1 1" size="7.2 0.1 1"/>
    <geom name="wall_north" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="7 10.1 1" size="7.2 0.1 1"/>
    <geom name="wall_west" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="-0.1 5 1" size="0.1 5.2 1"/>
    <geom name="wall_east" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="14.1 5 1" size="0.1 5.2 1"/>
    <geom name="wall_y6_west" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="1.2 6 1" size="1.2 0.05 1"/>
    <geom name="wall_y6_east" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="8.8 6 1" size="5.2 0.05 1"/>
    <geom name="wall_x8_low" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="8 0.45 1" size="0.05 0.45 1"/>
    <geom name="wall_x8_high" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="8 4.025 1" size="0.05 1.925 1"/>
    <geom name="wall_x10_low" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="10 6.725 1" size="0.05 0.675 1"/>
    <geom name="wall_x10_high" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="10 9.3 1" size="0.05 0.7 1"/>
    <geom name="obj_00_chair_base" type="box" group="1" contype="0" conaffinity="1" rgba="0.25 0.25 0.27 1" pos="2 8.8 0.02" size="0.28 0.28 0.02"/>
    <geom name="obj_00_chair_column" type="box" group="1" contype="0" conaffinity="1" rgba="0.55 0.55 0.58 1" pos="2 8.8 0.23" size="0.04 0.04 0.19"/>
    <geom name="obj_00_chair_seat" type="box" group="1" contype="0" conaffinity="1" rgba="0.12 0.12 0.16 1" pos="2 8.8 0.45" size="0.25 0.25 0.03"/>
    <geom name="obj_00_chair_back" type="box" group="1" contype="0" conaffinity="1" rgba="0.12 0.12 0.16 1" pos="1.78 8.8 0.76" size="0.03 0.24 0.28"/>
    <geom name="obj_01_plant_pot" type="box" group="1" contype="0" conaffinity="1" rgba="0.72 0.36 0.2 1" pos="0.6 0.6 0.2" size="0.18 0.18 0.2"/>
    <geom name="obj_01_plant_stem" type="box" group="1" contype="0" conaffinity="1" rgba="0.35 0.25 0.12 1" pos="0.6 0.6 0.5" size="0.03 0.03 0.1"/>
    <geom name="obj_01_plant_leaves" type="box" group="1" contype="0" conaffinity="1" rgba="0.16 0.56 0.2 1" pos="0.6 0.6 0.95" size="0.32 0.32 0.35"/>
    <geom name="obj_02_human_legs" type="box" group="1" contype="0" conaffinity="1" rgba="0.2 0.25 0.5 1" pos="6.5 9.2 0.43" size="0.17 0.12 0.43"/>
    <geom name="obj_02_human_torso" type="box" group="1" contype="0" conaffinity="1" rgba="0.8 0.3 0.3 1" pos="6.5 9.2 1.16" size="0.23 0.13 0.3"/>
    <geom name="obj_02_human_head" type="box" group="1" contype="0" conaffinity="1" rgba="0.9 0.72 0.56 1" pos="6.5 9.2 1.6" size="0.09 0.1 0.13"/>
    <geom name="obj_03_desk_top" type="box" group="1" contype="0" conaffinity="1" rgba="0.62 0.46 0.3 1" pos="4.5 9.4 0.73" size="0.6 0.35 0.02"/>
    <geom name="obj_03_desk_left" type="box" group="1" contype="0" conaffinity="1" rgba="0.55 0.4 0.26 1" pos="4.5 9.07 0.355" size="0.58 0.02 0.355"/>
    <geom name="obj_03_desk_right" type="box" group="1" contype="0" conaffinity="1" rgba="0.55 0.4 0.26 1" pos="4.5 9.73 0.355" size="0.58 0.02 0.355"/>
    <geom name="obj_04_cabinet_body" type="box" group="1" contype="0" conaffinity="1" rgba="0.5 0.55 0.62 1" pos="13.55 8.5 0.65" size="0.25 0.4 0.65"/>
    <geom name="obj_04_cabinet_handle" type="box" group="1" contype="0" conaffinity="1" rgba="0.85 0.85 0.85 1" pos="13.29 8.5 0.9" size="0.01 0.15 0.02"/>
    <geom name="obj_05_bin_body" type="box" group="1" contype="0" conaffinity="1" rgba="0.2 0.42 0.32 1" pos="13.5 0.5 0.22" size="0.16 0.16 0.22"/>
    <geom name="obj_06_plant_pot" type="box" group="1" contype="0" conaffinity="1" rgba="0.72 0.36 0.2 1" pos="13.3 9.5 0.2" size="0.18 0.18 0.2"/>
    <geom name="obj_06_plant_stem" type="box" group="1" contype="0" conaffinity="1" rgba="0.35 0.25 0.12 1" pos="13.3 9.5 0.5" size="0.03 0.03 0.1"/>
    <geom name="obj_06_plant_leaves" type="box" group="1" contype="0" conaffinity="1" rgba="0.16 0.56 0.2 1" pos="13.3 9.5 0.95" size="0.32 0.32 0.35"/>
    <geom name="obj_07_chair_base" type="box" group="1" contype="0" conaffinity="1" rgba="0.25 0.25 0.27 1" pos="7.4 0.6 0.02" size="0.28 0.28 0.02"/>
    <geom name="obj_07_chair_column" type="box" group="1" contype="0" conaffinity="1" rgba="0.55 0.55 0.58 1" pos="7.4 0.6 0.23" size="0.04 0.04 0.19"/>
    <geom name="obj_07_chair_seat" type="box" group="1" contype="0" conaffinity="1" rgba="0.12 0.12 0.16 1" pos="7.4 0.6 0.45" size="0.25 0.25 0.03"/>
    <geom name="obj_07_chair_back" type="box" group="1" contype="0" conaffinity="1" rgba="0.12 0.12 0.16 1" pos="7.4 0.38 0.76" size="0.24 0.03 0.28"/>
    <geom name="obj_08_human_legs" type="box" group="1" contype="0" conaffinity="1" rgba="0.2 0.25 0.5 1" pos="0.6 4.5 0.43" size="0.12 0.17 0.43"/>
    <geom name="obj_08_human_torso" type="box" group="1" contype="0" conaffinity="1" rgba="0.8 0.3 0.3 1" pos="0.6 4.5 1.16" size="0.13 0.23 0.3"/>
    <geom name="obj_08_human_head" type="box" group="1" contype="0" conaffinity="1" rgba="0.9 0.72 0.56 1" pos="0.6 4.5 1.6" size="0.1 0.09 0.13"/>
    <geom name="obj_09_desk_top" type="box" group="1" contype="0" conaffinity="1" rgba="0.62 0.46 0.3 1" pos="4.5 0.45 0.73" size="0.6 0.35 0.02"/>
    <geom name="obj_09_desk_left" type="box" group="1" contype="0" conaffinity="1" rgba="0.55 0.4 0.26 1" pos="4.5 0.12 0.355" size="0.58 0.02 0.355"/>
    <geom name="obj_09_desk_right" type="box" group="1" contype="0" conaffinity="1" rgba="0.55 0.4 0.26 1" pos="4.5 0.78 0.355" size="0.58 0.02 0.355"/>
    <geom name="obj_10_cabinet_body" type="box" group="1" contype="0" conaffinity="1" rgba="0.5 0.55 0.62 1" pos="9.2 4.5 0.65" size="0.25 0.4 0.65"/>
    <geom name="obj_10_cabinet_handle" type="box" group="1" contype="0" conaffinity="1" rgba="0.85 0.85 0.85 1" pos="9.46 4.5 0.9" size="0.01 0.15 0.02"/>
    <geom name="obj_11_bin_body" type="box" group="1" contype="0" conaffinity="1" rgba="0.2 0.42 0.32 1" pos="10.5 5.6 0.22" size="0.16 0.16 0.22"/>
    <geom name="obj_12_plant_pot" type="box" group="1" contype="0" conaffinity="1" rgba="0.72 0.36 0.2 1" pos="7.5 5.5 0.2" size="0.18 0.18 0.2"/>
    <geom name="obj_12_plant_stem" type="box" group="1" contype="0" conaffinity="1" rgba="0.35 0.25 0.12 1" pos="7.5 5.5 0.5" size="0.03 0.03 0.1"/>
    <geom name="obj_12_plant_leaves" type="box" group="1" contype="0" conaffinity="1" rgba="0.16 0.56 0.2 1" pos="7.5 5.5 0.95" size="0.32 0.32 0.35"/>
    <geom name="obj_13_chair_base" type="box" group="1" contype="0" conaffinity="1" rgba="0.25 0.25 0.27 1" pos="12 6.6 0.02" size="0.28 0.28 0.02"/>
    <geom name="obj_13_chair_column" type="box" group="1" contype="0" conaffinity="1" rgba="0.55 0.55 0.58 1" pos="12 6.6 0.23" size="0.04 0.04 0.19"/>
    <geom name="obj_13_chair_seat" type="box" group="1" contype="0" conaffinity="1" rgba="0.12 0.12 0.16 1" pos="12 6.6 0.45" size="0.25 0.25 0.03"/>
    <geom name="obj_13_chair_back" type="box" group="1" contype="0" conaffinity="1" rgba="0.12 0.12 0.16 1" pos="12 6.82 0.76" size="0.24 0.03 0.28"/>
    <geom name="goal" type="box" group="3" material="goal" contype="0" conaffinity="0" pos="12.0 3.0 0.25" size="0.25 0.25 0.25"/>
    <body name="agent" mocap="true" pos="1 1 0.33">
      <geom name="agent" type="sphere" group="0" size="0.33" rgba="0.9 0.1 0.1 1" contype="1" conaffinity="0"/>
      <camera name="eye" pos="0 0 0.12" xyaxes="0 -1 0 0 0 1" fovy="60.0"/>
      <site name="lidar" pos="0 0 0.02" size="0.02"/>
    </body>
  </worldbody>
</mujoco>
