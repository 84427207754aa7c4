# @package _global_
# scale=workstation, task=suitcase only (composed after conf/scale/workstation.yaml; issue 38): the training recipe
# of probe S8 (docs/suitcase.md), for training only -- the evaluation stays the paper's (8 s episodes, the full size /
# mass / pose ranges, every termination, success = lifted >= 3 cm clear and upright for >= 0.5 s):
#   python -m blinddex.train task=suitcase variant=privileged scale=workstation seed=0 train.iterations=500
# It does not lift yet (S8: 0 % of 512 at 500; the bar touched in 85 % of the episodes). Each switch was kept by one
# probe against the run before it (privileged, seed 0; AMD EPYC, 2 cores; section named by the probe):
# - alive 1 / s instead of the task yaml's 5 / s, the case contact a training penalty until iteration 300 and the
#   spawn ramp [100, 300] (S1, S2: S1 also softened the table contact, and 80 % of its 512 evaluated episodes
#   ended by it; S2 kept that contact a termination and 96 % reached the time-out);
# - the actor starting with the right plate over the bar (S5, `algo.init_action_mean`: the pose of
#   scripts/suitcase_hold_pose.py above=0.15 behind=0.05): handle-contact reward 6.9 per training episode at 101-150
#   against S2's 0.001;
# - the training harness faded over [250, 500] (S6, `curriculum.balance_assist`): no training falls (S5: 5-32 %),
#   foot slides in evaluation 2.3 % of 512 against S5's 70.9 %, the case touched in 99.8 % (S5 16.2 %);
# - the lr's KL rule from iteration 301, floor 1e-5 (S8): at the scale's fixed 3e-4 every update moved the policy by
#   KL 0.14-0.24 and the run blew up at 306 (S7: KL 22-468, 93 % of the episodes ended by the joint-velocity
#   limit); with the rule KL 0.02 throughout (S8, 512 evaluated episodes at 500: the bar touched in 85 %).
algo:
  adaptive_from: 301
  min_lr: 1.0e-5
  init_action_mean: {waist_yaw_joint: 1.41, waist_roll_joint: -2.08, waist_pitch_joint: 0.4,
                     right_shoulder_pitch_joint: -2.25, right_shoulder_roll_joint: -1.35,
                     right_shoulder_yaw_joint: 0.47, right_elbow_joint: -0.35, right_wrist_roll_joint: -1.75,
                     right_wrist_pitch_joint: 0.66, right_wrist_yaw_joint: -0.72}
task:
  rewards:
    alive: {weight: 1.0}
curriculum:
  spawn_ramp_iterations: [100, 300]
  soft_terminations:
    illegal_case_contact: {penalty: -0.005, until_iteration: 300}
  balance_assist: {tilt_stiffness: 300.0, height_stiffness: 3000.0, ramp_iterations: [250, 500]}
