<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ptos_servo</name>
  <version>0.1.0</version>
  <description>Robust proximate time-optimal servomechanism (Cheng and Hu, 2014) for point-to-point servo positioning: 500 Hz controller node, PMSM simulator node, MCAP recording, replay and analysis.</description>
  <maintainer email="maintainers@ptos-servo.org">ptos_servo maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ptos_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- MCAP bags: mcap-ros2-support is rosdep's pip key (rosdistro rosdep/python.yaml); the
       pip package requires mcap, which has no rosdep key of its own and comes with it.
       Versions are pinned in requirements.txt (make setup installs them). -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- CANopen (ptos_servo.canopen, ptos_sim.canopen): python-can and python-canopen, versions
       pinned in requirements.txt -->
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-canopen</exec_depend>
  <!-- python-can's slcan interface (serial-line CAN adapters; ptos canopen-drive on one) -->
  <exec_depend>python3-serial</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>test_msgs</test_depend>
  <!-- rosbags (the tests' independent bag reader) has no rosdep key: requirements.txt -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
