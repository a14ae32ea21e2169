<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- The ROS 2 package of petcat, for a colcon workspace: docs/ros2_workspace.md.
     tests/test_ros_package.py checks that every ROS package the code imports is listed. -->
<package format="3">
  <name>petcat</name>
  <version>0.1.0</version>
  <description>A ROS 2 Jazzy node graph that makes a simulated Unitree Go1 live like a cat:
    a MuJoCo sim node, a skill executor and a brain (python bringup/run_all.py, or
    ros2 launch petcat petcat.launch.py).</description>
  <maintainer email="petcat@example.com">petcat maintainers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Python packages with rosdep keys; MuJoCo, PyTorch, Stable-Baselines3 and gymnasium
       come from pip (pip install -e . in the workspace's Python, see the doc). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
