# Every kind of model error a campaign can sample (campaigns.distributions): inertia and
# gravity (mass) scales, friction and disturbance, initial state and measurement noise.
# cnf_fuzzy_montecarlo --distribution config/campaigns/full_model_error.yaml
inertia_scale: {uniform: [0.8, 1.2]}
mass_scale: {uniform: [0.9, 1.1]}
viscous_scale: {uniform: [0.5, 1.5]}
coulomb_scale: {uniform: [0.5, 1.5]}
disturbance_amplitude_scale: {uniform: [0.0, 2.0]}
disturbance_frequency_scale: {loguniform: [0.5, 2.0]}
# added to q(0) [rad] and qdot(0) [rad/s], drawn per joint
initial_position_offset: {normal: [0.0, 0.02]}
initial_velocity_offset: {normal: [0.0, 0.05]}
# standard deviations of white noise on the measured q [rad] and qdot [rad/s]
position_noise: {constant: 0.0005}
velocity_noise: {constant: 0.005}
# the controller reads the measurement of the tick before (an integer number of ticks)
measurement_delay: {constant: 1}
# (armature_scale, damping_scale, frictionloss_scale: plant.engine mujoco only; per_joint:
# true beside a kind draws a scale once per joint, as config/campaigns/robustness.yaml does)
