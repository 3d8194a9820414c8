# Record a bag to identify the drive from (docs/identification.md; README, "Your own
# robot"): the trajectory generator's excitation reference, model/reference.py Eq. (X1).
# Give it after your own parameter file, to the trajectory generator (and the bringup):
#   ros2 run cnf_fuzzy_ros trajectory_generator --ros-args --params-file robot.yaml \
#       --params-file config/identification.yaml
#   cnf_fuzzy_bringup --urdf config/robots/ur5e.urdf --config config/identification.yaml
# Then: cnf_fuzzy_identify BAG --urdf YOUR.urdf --out drive.yaml.
# Checked by test/unit/test_identification.py.
/**:
  ros__parameters:
    reference:
      mode: excitation
      # K harmonics of the base frequency per joint: a period of 1 / f0 = 10 s; record
      # whole periods (the bringup's --duration 20: two)
      excitation_base_frequency: 0.1
      excitation_harmonics: 5
      # each joint within offset +- amplitude (default: 0.5 rad inside the URDF's limits),
      # its URDF velocity limit and this acceleration (keep it below control.accel_limit)
      excitation_max_acceleration: 10.0
    model:
      # the paper arm only (model.source paper): the textbook G that
      # config/robots/paper_arm.urdf describes (errata E9; the printed G1 term in cos q2
      # comes from no URDF, so a fit against the URDF could not explain it)
      gravity_first_angle: q1
