<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cable_gallop_ros</name>
  <version>0.1.0</version>
  <description>
    Dry-galloping stability monitor for stay cables: precomputes a cable
    stability model and monitors wind and cable state as a ROS 2 node.
  </description>
  <maintainer email="devs@example.org">cable_gallop_ros developers</maintainer>
  <license>Apache-2.0</license>
  <url type="website">https://example.org/cable_gallop_ros</url>
  <author email="devs@example.org">cable_gallop_ros developers</author>

  <!--
    Every key is a Jazzy rosdep key (ROS packages of the jazzy distribution, or
    entries of rosdep/base.yaml and rosdep/python.yaml). test/test_dependencies.py
    checks that everything the package, its launch file and its tests import is
    declared here and in setup.py, and that nothing here is left unused; its
    IMPORTS table maps each import to its key and pip name.
  -->
  <buildtool_depend>python3-setuptools</buildtool_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- accelerometers: sensor_msgs/msg/Imu (the shipped vibration bags; play publishes them) -->
  <exec_depend>sensor_msgs</exec_depend>
  <!-- load cells: geometry_msgs/msg/WrenchStamped (imported by its type name) -->
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- only the launch file imports these -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- the live web dashboard (cable-gallop dashboard) -->
  <exec_depend>python3-aiohttp</exec_depend>
  <!--
    mcap, lz4 and zstandard have no rosdep keys; mcap-ros2-support (a pip key of
    rosdep/python.yaml) installs mcap, which requires lz4 and zstandard.
  -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!--
    Archive replay on a Dask cluster (the scheduler option of replay) needs
    dask[distributed], which has no rosdep key: pip install 'cable_gallop_ros[cluster]'.
    Without it that option is one error line; everything else runs.
  -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>builtin_interfaces</test_depend>
  <!--
    strid (an independent SSI-cov implementation the vibration tests compare with) has
    no rosdep key: the test extra of setup.py installs it; without it that test skips.
  -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
