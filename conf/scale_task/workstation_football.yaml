# @package _global_
# scale=workstation, task=football only (composed after conf/scale/workstation.yaml; issue 36): the recipe of
# probe R22 (docs/football.md), from scratch (no init_from), for training only -- the evaluation stays the
# paper's (6 s episodes, the full spawn rectangle, the real ball, every termination, success = > 1 s of contact):
#   python -m blinddex.train task=football variant=privileged scale=workstation seed=0 train.iterations=1500
# Each switch was added by one probe against the run before it (privileged, seed 0; AMD EPYC / Intel Xeon, 2 cores;
# the figures and curves are in docs/football.md, section named by the probe):
# - alive 1 / s instead of the task yaml's 5 / s: at 5 / s being alive pays 26.8 per episode against
#   foot_above_ball's 0.48 and the robot stands 0.43 m from the ball; at 1 / s the sole comes to 0.28 m (probes of
#   2026-12-18);
# - the terminations loosened for training and ramped back (R2: evaluated contact 1.6 % of 4096 episodes against
#   the former preset's 0.1 %) and the shin's touch a small penalty instead of an end until iteration 400;
# - the potential-based approach term `foot_ball_approach` (R5: the training contact survives the terminations'
#   return, where foot_above_ball alone pays standing near the ball every second);
# - a slow ball, ramped out over 300-600 (R6 at 5 N s/m: ten times R5's contact; R8 at 50: 61 % of the training
#   episodes hold the ball > 1 s, every one by pressing its side with the sole on the floor), its damping gated
#   on the sole being above the ball's top (R15, `task.ball.slow_ball_gate`): only a touch from above slows it;
# - contact paid only from above (R9, `min_sole_height` 0.05 m) and the top kernel aimed at the ball's top
#   (R10, `target_height` 0.11 m);
# - a training harness (R11, `curriculum.balance_assist`: tilt and height springs, faded over 250-500): training
#   episodes reach the time-out instead of falling while the trap is learned;
# - the actor starting with the right knee up (R21, `algo.init_action_mean`: the sole 0.29 m up, behind and above
#   the ball): every earlier run kept the sole on the floor; R21 put it on the ball's top in 97.8 % of the contact
#   steps, evaluated success 1.6 % at 565 iterations and 8.4 % at 700 (512 episodes);
# - the lr's KL rule from iteration 601 (floor 1e-4) instead of the scale's 800 (R22: the KL per update at the
#   fixed 3e-4 was 0.14-0.56, ten to thirty times the target; with the rule 0.04): evaluated success 17.8 % at 700
#   against R21's 8.4 % (512 episodes, the same checkpoint at 600 continued both ways).
# A warm start from the walking prior (init_from=prior) needs algo.critic_warmup_iterations=10 (its first update
# otherwise moves the actor on a critic that predicts walking returns: falls 59 % at iterations 41-50) and
# algo.init_action_mean=null (applied after a warm start, the knee-up bias overwrites the prior's for three joints);
# it is not part of this recipe, which learns from scratch. The distilled student (DAgger) trains under the same
# curricula; the two algo keys only set its start (init_action_mean) or do nothing (adaptive_from: PPO's lr rule).
# The blind rows are not trained from this recipe alone (B1, B2: 0 % at 795 iterations; the paper's from-scratch
# route). What made them (docs/football.md, B4 / B6; the README gives the commands): DAgger from R22 with these
# curricula off (D1: 25.5 % of 4096), then PPO from D1's actor with the kickstarting term toward R22
# (`'algo.kickstart={coef: 1.0, ...}'`, `teacher=<R22>`): without it PPO loses D1's trap within 20-50 updates
# (B3b: training success 12 % -> 3.7 %), with it the trap is kept (B4: ~15 % through 150 iterations; Blind-SE
# 26.6 % of 4096; Blind+SE, B6: 19.0 % at 400, still rising); faded out once the critic is warm, the trap goes
# again (B7: B4 from 150 with the term to 0 at 350, training success 16 % -> 10 %, 12.5 % of 512 at 450), so keep
# it on for as long as PPO runs. Those runs need a teacher and a student, so the term is not set here.
algo:
  adaptive_from: 601
  init_action_mean: {right_hip_pitch_joint: -3.6, right_knee_joint: 5.6, right_ankle_pitch_joint: -2.0}
task:
  ball:
    slow_ball_gate: 0.05
  rewards:
    alive: {weight: 1.0}
    foot_above_ball: {target_height: 0.11}
    foot_ball_approach: {weight: 10.0, std: 0.3}
    foot_ball_contact: {min_sole_height: 0.05}
curriculum:
  soft_terminations:
    support_foot_motion: {param: max_distance, start_value: 0.4, ramp_iterations: [150, 400]}
    ball_displacement: {param: max_distance, start_value: 1.0, ramp_iterations: [150, 400]}
    illegal_ball_contact: {penalty: -0.001, until_iteration: 400}
  object_damping: {start_value: 50.0, ramp_iterations: [300, 600]}
  balance_assist: {tilt_stiffness: 300.0, height_stiffness: 3000.0, ramp_iterations: [250, 500]}
