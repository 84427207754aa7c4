# @package _global_
# scale=workstation, task=football only (composed after conf/scale/workstation.yaml; issue 36). Measured with the
# walking prior as the starting point, which the command line gives for the RL variants (the DAgger student
# learns from its teacher instead):
#   python -m blinddex.train task=football variant=privileged scale=workstation init_from=prior
# Each value below from one probe against the one before it (privileged, seed 0, 150 iterations at this preset,
# training episodes; docs/football.md "Issue 36"):
# - the critic warm-up: init_from=prior alone keeps the walker's balance for a few iterations only (falls 59 % of
#   the episodes at iterations 41-50: the first update, KL 5.9, moves the actor on a critic that predicts walking
#   returns); with 10 critic-only iterations first, falls 7 % and 65 % of the episodes reach the 6 s time-out at
#   iterations 131-150;
# - a survival bonus of 1 / s instead of the task yaml's 5 / s: at 5 / s being alive pays 26.8 per episode and
#   foot_above_ball 0.48 (iterations 131-150), and the robot stands 0.43 m from the ball and never touches it; at
#   1 / s the right sole comes to 0.28 m and touches the ball (0.003 s per episode), at the price of survival (29 %
#   of the episodes reach the time-out). Standing still is no longer the optimum.
# Neither makes the policy trap the ball yet (success 0): see docs/football.md for what was tried beside them.
algo:
  critic_warmup_iterations: 10
task:
  rewards:
    alive: {weight: 1.0}
