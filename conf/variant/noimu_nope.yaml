# -IMU-PE: joint encoders only (no IMU, no previous action).
name: noimu_nope
label: "-IMU-PE"
policy_terms: [command, q_rel, qd]
history: 1
learner: ppo
