<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>robot_dynamics</name>
  <version>0.1.0</version>
  <description>Feedforward joint torques with the Lagrange–Euler model: a node that publishes effort commands and
    each term (inertia, Coriolis/centrifugal, gravity), bag replay and offline processing, closed forms.</description>
  <maintainer email="dev@robot-dynamics.local">robot_dynamics developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-sympy</exec_depend>
  <!-- pip: the bag writer's fast paths need exactly this rosbags (rosdep installs the newest; another release
       works, message by message, and `process` says so). setup.py's extras pin the same. -->
  <exec_depend version_eq="0.11.9">python3-rosbags-pip</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>pinocchio</test_depend>
  <test_depend>example-robot-data</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
