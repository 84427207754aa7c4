# -IMU+PE: joint encoders and the previous action only (no IMU).
name: noimu_pe
label: "-IMU+PE"
policy_terms: [command, q_rel, qd, last_action]
history: 1
learner: ppo
