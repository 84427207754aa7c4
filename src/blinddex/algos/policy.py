"""The acting policy of collection and evaluation: the actor, plus the state estimator for +SE variants."""

from __future__ import annotations

from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential

from blinddex.algos.estimator import Estimator
from blinddex.errors import CheckpointError


def sync_se_initial(env, estimator: Estimator) -> None:
    """+SE episodes start from the mean of the estimator's target statistics (kept current by the trainer)."""
    env.se_initial = estimator.target_norm.mean.detach().to("cpu", copy=True)  # the env lives on the CPU


def acting_policy(env, actor: TensorDictModuleBase, estimator: Estimator | None) -> TensorDictModuleBase:
    """`actor`, followed for a +SE env by the estimator writing `estimate` (the env feeds it back as z_hat(t-1))."""
    if not env.se_feedback:
        return actor
    if estimator is None:
        raise CheckpointError("a +SE variant's policy needs its state estimator")
    sync_se_initial(env, estimator)
    return TensorDictSequential(actor, TensorDictModule(estimator.estimate, in_keys=["policy"], out_keys=["estimate"]))
