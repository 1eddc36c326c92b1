<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ncs_ltl</name>
  <version>0.1.0</version>
  <description>
    Energy-aware networked control under LTL specifications: tube-based abstraction,
    Spot planning, a self-triggered controller, and ROS 2 plant/controller nodes with MCAP logging.
  </description>
  <maintainer email="ncs-ltl@example.org">ncs_ltl developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Run-time dependencies. setup.py's install_requires and its 'ros' extra list the same for pip
       (test/test_dependencies.py checks that every import is declared there). Every key below has a
       rosdep rule for Jazzy on Ubuntu Noble (checked against ros/rosdistro: jazzy/distribution.yaml,
       rosdep/python.yaml, rosdep/base.yaml). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- launch/ncs_ltl.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- A pip rule in rosdep/python.yaml; it brings mcap (and mcap's zstandard) with it. -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- No rosdep key exists for these (none for osqp, ompl's Python bindings, spottl, mcap, zstandard,
       highspy, foxglove-sdk or dask): install them with pip, as the README says:
         pip install 'osqp>=1.0,<2' 'ompl>=2.0,<3' 'spottl>=2.13,<2.14' 'highspy>=1.16,<2' 'mcap>=1.2,<2' 'zstandard>=0.21,<1' 'foxglove-sdk>=0.30,<0.31' 'dask>=2024.1,<2027' 'distributed>=2024.1,<2027'
       They are deliberately not listed as exec_depend, so that rosdep resolves this file. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
