# +IMU+PE: IMU (projected gravity, angular velocity) and the previous action a_{t-1}.
name: imu_pe
label: "+IMU+PE"
policy_terms: [projected_gravity, ang_vel, command, q_rel, qd, last_action]
history: 1        # paper: K = 1 for locomotion
learner: ppo
