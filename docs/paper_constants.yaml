# Numbers the prose may print without a record: constants of the paper, of its units and
# of the configuration that config/paper.yaml and params/schema.py do not hold as values.
# Read by cnf_fuzzy_ros/report/traced_numbers.py (test/unit/test_traced_numbers.py).  A
# phrase allows the numbers inside it, and only where the prose has the whole phrase.
constants:
  - phrase: 1 kHz
    reason: the paper's control rate (simulation.control_rate is 1000 Hz)
  - phrase: Q = 50 I
    reason: the paper's Lyapunov weight (control.lyapunov_q holds the 16 entries)
  - phrase: 2-DOF
    reason: the paper's arm has two joints
  - phrase: 6-DOF
    reason: the UR5e has six joints
  - phrase: 0–101
    reason: ROS 2's documented domain IDs that are safe on Linux (DDS ports below the ephemeral range)
  - pattern: '9\.81\)? m/s²'
    reason: standard gravity, as Pinocchio's default gravity (0, 0, -9.81) m/s² has it
  - pattern: 'π/(?:24|12|6)\b'
    reason: the paper's membership width π/24 and centres ±π/12, ±π/6 (fuzzy.width and fuzzy.centers hold them as decimals)
  - phrase: 2.4 cos q2
    reason: the paper's printed M11 = 3.46 + 2.4 cos q2 (2 a3)
  - phrase: 2.4 − 1.44 cos² q2
    reason: det M = a1 a2 − a2² − a3² cos² q2 with the paper's printed a1, a2, a3
  - pattern: 's_2 / s_1 < 2\.04|a ratio of 2\.04'
    reason: (a1 a2 − a3²) / a2² with the paper's printed a1, a2, a3, the bound of a per-joint inertia ratio for det M > 0 (docs/campaigns.md)
  - phrase: a ratio ≤ 1.5
    reason: 1.2 / 0.8, the largest ratio of two per-joint inertia scales of config/campaigns/robustness.yaml
  - phrase: 2π / 2¹⁶ = 9.6e-5 rad
    reason: one count of a 16-bit encoder
