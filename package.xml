<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cnf_fuzzy_ros</name>
  <version>0.1.0</version>
  <description>Composite nonlinear feedback with adaptive fuzzy compensation for robot manipulators: plant, trajectory and controller nodes</description>
  <maintainer email="maintainers@cnf-fuzzy-ros.invalid">cnf_fuzzy_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS client library and message/service packages -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>

  <!-- Python libraries (rosdep keys from rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- Numba: the compiled law and plant kernels, on every arm (control/, sim/) -->
  <exec_depend>python3-numba</exec_depend>
  <!-- plotly: the interactive report pages (report/interactive_*.py); Debian and Ubuntu
       package python3-plotly, the rosdep key of rosdistro rosdep/python.yaml -->
  <exec_depend>python3-plotly</exec_depend>
  <!-- Pinocchio: an arm's model from its URDF (model/urdf_model.py) -->
  <exec_depend>pinocchio</exec_depend>
  <!-- Campaigns (tuning, Monte Carlo): Optuna, Dask distributed and cmaes (the tuner's
       optional CMA-ES sampler) have no rosdep key (rosdistro rosdep/python.yaml, checked
       2026-12-17); pip install '.[campaigns]'. -->
  <!-- MuJoCo as the plant engine (plant.engine: mujoco): PyPI mujoco-core has no rosdep
       key (rosdistro rosdep/python.yaml has none for it); pip install '.[mujoco]'. -->
  <!--
    rosbags (>= 0.11) is also needed at run time, but rosdistro has no
    rosdep key for it (neither python3-rosbags nor python3-rosbags-pip),
    so listing it here would make `rosdep install` fail.  It is declared in
    setup.py install_requires instead; install it with `pip install rosbags`.
  -->

  <!-- The documentation site (docs/conf.py, Sphinx with myst-parser; rosdoc2 builds it) -->
  <doc_depend>python3-sphinx</doc_depend>
  <doc_depend>python3-myst-parser</doc_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
    <rosdoc2>rosdoc2.yaml</rosdoc2>
  </export>
</package>
