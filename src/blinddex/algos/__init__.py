"""Learners behind one interface (`learner.Learner`, found by name in `registry`): PPO, DAgger; and the state
estimator trained beside them."""
