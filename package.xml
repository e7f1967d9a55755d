<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ftc_ros</name>
  <version>0.1.0</version>
  <description>
    Integrated freeway traffic control (VSL + lane-change advice + ramp metering) by
    Q-learning with adjacent arterial signal state, after Yuan and Ioannou, on Eclipse SUMO.
    Holds the Python packages ftc_ros (agent), arterial_ros (signal planner) and
    sim_ros (SUMO simulator node and corridor tools).
  </description>
  <maintainer email="maintainers@ftc-ros.invalid">ftc_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- Installed with pip beside the ROS install from requirements-ros.txt (README, "On a
       ROS 2 Jazzy install"): SUMO 1.28 (libsumo, the seam's SUMO API; sumolib, traci;
       eclipse-sumo, the sumo and netconvert binaries), which has no rosdep key; rosbags
       (the recorder and the bag tools), whose key python3-rosbags-pip rosdep installs with
       pip, which Ubuntu 24.04 refuses (PEP 668) unless told otherwise; gymnasium and
       pettingzoo (ftc_ros/envs only). requirements.txt is for a machine without ROS: it
       installs rclpy from PyPI too. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
