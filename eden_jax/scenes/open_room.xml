<mujoco model="open_room">
  <!-- Written by eden_jax/scenes/generate_miniworld.py; see scenes/README.md for the conventions. -->
  <option timestep="0.05"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset>
    <!-- mjx.ray needs at least one material in the model. -->
    <material name="wall" rgba="0.75 0.72 0.65 1"/>
    <material name="floor" rgba="0.35 0.35 0.38 1"/>
    <material name="goal" rgba="0.1 0.2 0.9 1"/>
  </asset>
  <worldbody>
    <light pos="5 5 8" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" group="0" material="floor" contype="0" conaffinity="0" pos="5 5 0" size="5 5 0.1"/>
    <geom name="ceiling" type="box" group="4" rgba="0.9 0.9 0.9 1" contype="0" conaffinity="0" pos="5 5 1.51" size="5 5 0.01"/>
    <geom name="wall_south" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="5 -0.1 0.75" size="5.2 0.1 0.75"/>
    <geom name="wall_north" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="5 10.1 0.75" size="5.2 0.1 0.75"/>
    <geom name="wall_west" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="-0.1 5 0.75" size="0.1 5.2 0.75"/>
    <geom name="wall_east" type="box" group="1" material="wall" contype="0" conaffinity="1" pos="10.1 5 0.75" size="0.1 5.2 0.75"/>
    <geom name="tag_00" type="box" group="2" contype="0" conaffinity="0" rgba="1.000 0.250 0.250 1" pos="0.833333 0.005 1" size="0.25 0.005 0.25"/>
    <geom name="tag_01" type="box" group="2" contype="0" conaffinity="0" rgba="0.131 0.977 0.392 1" pos="0.833333 9.995 1" size="0.25 0.005 0.25"/>
    <geom name="tag_02" type="box" group="2" contype="0" conaffinity="0" rgba="0.544 0.047 0.909 1" pos="2.5 0.005 1" size="0.25 0.005 0.25"/>
    <geom name="tag_03" type="box" group="2" contype="0" conaffinity="0" rgba="0.804 0.692 0.004 1" pos="2.5 9.995 1" size="0.25 0.005 0.25"/>
    <geom name="tag_04" type="box" group="2" contype="0" conaffinity="0" rgba="0.008 0.671 0.822 1" pos="4.16667 0.005 1" size="0.25 0.005 0.25"/>
    <geom name="tag_05" type="box" group="2" contype="0" conaffinity="0" rgba="0.922 0.057 0.521 1" pos="4.16667 9.995 1" size="0.25 0.005 0.25"/>
    <geom name="tag_06" type="box" group="2" contype="0" conaffinity="0" rgba="0.370 0.983 0.147 1" pos="5.83333 0.005 1" size="0.25 0.005 0.25"/>
    <geom name="tag_07" type="box" group="2" contype="0" conaffinity="0" rgba="0.270 0.231 1.000 1" pos="5.83333 9.995 1" size="0.25 0.005 0.25"/>
    <geom name="tag_08" type="box" group="2" contype="0" conaffinity="0" rgba="0.970 0.414 0.117 1" pos="7.5 0.005 1" size="0.25 0.005 0.25"/>
    <geom name="tag_09" type="box" group="2" contype="0" conaffinity="0" rgba="0.038 0.896 0.566 1" pos="7.5 9.995 1" size="0.25 0.005 0.25"/>
    <geom name="tag_10" type="box" group="2" contype="0" conaffinity="0" rgba="0.712 0.002 0.786 1" pos="9.16667 0.005 1" size="0.25 0.005 0.25"/>
    <geom name="tag_11" type="box" group="2" contype="0" conaffinity="0" rgba="0.650 0.838 0.012 1" pos="9.16667 9.995 1" size="0.25 0.005 0.25"/>
    <geom name="tag_12" type="box" group="2" contype="0" conaffinity="0" rgba="0.067 0.499 0.933 1" pos="0.005 1 1" size="0.005 0.25 0.25"/>
    <geom name="tag_13" type="box" group="2" contype="0" conaffinity="0" rgba="0.988 0.163 0.349 1" pos="9.995 1 1" size="0.005 0.25 0.25"/>
    <geom name="tag_14" type="box" group="2" contype="0" conaffinity="0" rgba="0.212 0.998 0.290 1" pos="0.005 3 1" size="0.005 0.25 0.25"/>
    <geom name="tag_15" type="box" group="2" contype="0" conaffinity="0" rgba="0.436 0.103 0.962 1" pos="9.995 3 1" size="0.005 0.25 0.25"/>
    <geom name="tag_16" type="box" group="2" contype="0" conaffinity="0" rgba="0.882 0.588 0.030 1" pos="0.005 5 1" size="0.005 0.25 0.25"/>
    <geom name="tag_17" type="box" group="2" contype="0" conaffinity="0" rgba="0.000 0.768 0.732 1" pos="9.995 5 1" size="0.005 0.25 0.25"/>
    <geom name="tag_18" type="box" group="2" contype="0" conaffinity="0" rgba="0.854 0.017 0.628 1" pos="0.005 7 1" size="0.005 0.25 0.25"/>
    <geom name="tag_19" type="box" group="2" contype="0" conaffinity="0" rgba="0.477 0.944 0.079 1" pos="9.995 7 1" size="0.005 0.25 0.25"/>
    <geom name="tag_20" type="box" group="2" contype="0" conaffinity="0" rgba="0.180 0.328 0.993 1" pos="0.005 9 1" size="0.005 0.25 0.25"/>
    <geom name="tag_21" type="box" group="2" contype="0" conaffinity="0" rgba="0.996 0.310 0.194 1" pos="9.995 9 1" size="0.005 0.25 0.25"/>
    <geom name="goal" type="box" group="3" material="goal" contype="0" conaffinity="0" pos="7.5 2.5 0.25" size="0.25 0.25 0.25"/>
    <body name="agent" mocap="true" pos="1 1 0.25">
      <geom name="agent" type="sphere" group="0" size="0.25" rgba="0.9 0.1 0.1 1" contype="1" conaffinity="0"/>
      <camera name="eye" pos="0 0 0.35" xyaxes="0 -1 0 0 0 1" fovy="60.0"/>
      <site name="lidar" pos="0 0 0.05" size="0.02"/>
    </body>
  </worldbody>
</mujoco>
