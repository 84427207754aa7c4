# python -m blinddex.train task=locomotion variant=imu_pe seed=0 [scale=workstation|quick|smoke] [key=value ...]
defaults:
  - train_schema
  - task: locomotion
  - variant: imu_pe
  - robot: g1
  - algo: ppo
  - logger: wandb_offline
  - _self_
  - scale: paper          # after _self_: a scale overrides env / train / eval sizes set below
  - optional scale_task: ${scale}_${task}   # a scale's settings for one task (conf/scale_task/<scale>_<task>.yaml)
  - override hydra/job_logging: stdout

seed: 0
runs_root: runs                          # relative to the directory you launch from
run_dir: ${runs_root}/${task.name}/${variant.name}/seed${seed}
force: false                             # true: move an existing run dir aside (<dir>.old-<time>) and start over
teacher: null                            # distilled (DAgger) and algo.kickstart: teacher run dir or checkpoint;
                                         # null = the same task/seed's privileged run under runs_root
init_from: null                          # warm start: a run directory, a checkpoint.pt, a prior file, or `prior`
                                         # (priors/g1_walking.pt, made by python -m blinddex.priors make). Its
                                         # actor and critic are carried over through the two observation layouts:
                                         # shared terms' first-layer columns (newest frame) and normalizer
                                         # statistics copied, this run's own terms zero, walking's velocity command
                                         # folded into the bias as 0, hidden / output layers and the action std
                                         # copied (algos/warmstart.py). A source that cannot be mapped (other hidden
                                         # sizes or action dim, no shared term) is refused before the run starts; a
                                         # resumed run keeps its checkpoint. config.yaml records the source as
                                         # init_from_resolved; null = networks initialized as usual
init_from_parts: [actor, critic]         # which networks init_from warm-starts ([actor]: the critic starts fresh)
fork_from: null                          # a run directory: this new run starts from its checkpoint -- networks,
                                         # optimizer, normalizers, random states, iteration, its metrics.jsonl up
                                         # to there -- and goes on with this config (a branch for a paired probe:
                                         # one change from one checkpoint). config.yaml's history records the
                                         # source, its commit and what changed; the source is not touched. Applied
                                         # once: a fork that stopped resumes from its own files
device: auto                             # the learner's device: auto | cpu | cuda | cuda:N (auto = the first CUDA
                                         # GPU if PyTorch sees one, else cpu). The physics always runs on MuJoCo's
                                         # CPU threads; networks, optimizers, GAE and the estimator live on the
                                         # device; the choice is device_resolved in config.yaml and in train.log

env:
  num_envs: 4096
  nthread: 0                             # MuJoCo threads; 0 = all cores (env.backend=batch)
  backend: batch                         # physics: batch = MuJoCo's C engine on a thread pool (float64);
                                         # warp = MuJoCo Warp (float32; pip install -e '.[warp]'), on
                                         # env.warp.device; same tasks, terms and randomization
  warp:
    device: cpu                          # a Warp device: cuda (cuda:0, ...) on a GPU machine; cpu runs
                                         # Warp's CPU device (slow; for parity tests and smoke runs)
    nconmax: 64                          # contacts per world (pooled over the worlds); a G1 lying on the
                                         # floor has ~15 (null = MuJoCo Warp's guess: 48)
    njmax: 320                           # constraint rows per world (a lying G1: ~80, 4 per pyramidal
                                         # contact plus joint limits; null = MuJoCo Warp's guess: 64, too
                                         # few: an overflowing world fails and is reset, logged)
train:
  iterations: ${task.iterations}
  checkpoint_every: 100                  # iterations between atomic checkpoint writes (and at the end)
  torch_threads: 0                       # 0 = torch's default
  precision: auto                        # network passes: auto | fp32 | bf16 (autocast of the MLPs only; losses,
                                         # log-probs, KL, GAE, normalizers and optimizer state stay fp32). auto =
                                         # bf16 where the CPU (AMX / AVX-512 BF16) or GPU has native bf16 units;
                                         # the choice is train.precision_resolved in config.yaml and in train.log
  video_every: 500                       # render a rollout of the current policy (deterministic, one env, the
                                         # true and the estimated object) every this many iterations, at a
                                         # checkpoint: <run>/videos/it<N>.mp4 and wandb "rollout"; 0 = never;
                                         # a machine without OpenGL logs one warning and trains on
  video_seconds: 4.0                     # length of each video (capped at the episode's time-out)
  max_diverged_frac: 0.05                # stop with an error when more than this fraction of the envs'
                                         # simulations fail (diverge) in one iteration; fewer are reset,
                                         # counted in sim_failures and never bootstrapped
curriculum:                              # training-only schedules (evaluation always runs the full task)
  push_ramp_iterations: null             # [start, full]: pushes off before iteration `start`, their strength
                                         # rising linearly to the task's at `full` (tasks with a push event);
                                         # null = full pushes from the first iteration (mjlab, the paper's setting)
  spawn_ramp_iterations: null            # [start, full]: objects placed at the task's `spawn.first` point before
                                         # iteration `start`, the spawn region growing linearly around it to the
                                         # full region at `full` (football; suitcase and skateboard: the region
                                         # and its yaw range, from the object unrotated at `first`); null = the
                                         # full region
  soft_terminations: null                # termination name -> how training softens it (envs/soft_terminations.py):
                                         # {penalty: -1.0, until_iteration: 200}: for iterations 1..200 it ends
                                         # no episode, each control step it holds adds `penalty` to the reward
                                         # (logged as episode/reward/soft/<name>); and/or {param: max_tilt_deg,
                                         # start_value: 80.0, ramp_iterations: [0, 300]}: that parameter moves
                                         # from start_value to the task's value over [start, full]; a name that
                                         # is no termination of the task is an error listing them; null = off
  start_on_object: null                  # {share: 0.3, ramp_iterations: [start, full]}: a reverse curriculum,
                                         # that share of the training resets starts in the task's goal contact
                                         # (football: the right foot raised over a ball placed under its sole,
                                         # task.ball.on_foot; skateboard: over the deck of a board placed under
                                         # it, task.board.on_deck), the share falling linearly to 0 over [start,
                                         # full]; evaluation never does; null = off (football, skateboard)
  object_damping: null                   # {start_value: 5.0, ramp_iterations: [start, full]}: a slow object,
                                         # each training reset gives it a damping of its translation, vertical
                                         # included (N s/m: a force -D v on its centre), falling linearly from
                                         # start_value to 0 (the real object) over [start, full]; a touched ball
                                         # stops ~0.14 s after the last touch (football, 5 N s/m: sent at 1 m/s,
                                         # it stops within ~0.14 m instead of rolling metres); evaluation never;
                                         # null = off (football only)
  balance_assist: null                   # {tilt_stiffness: 300.0, height_stiffness: 3000.0, ramp_iterations:
                                         # [start, full]}: a harness, a torque on the pelvis toward upright
                                         # (N m/rad of tilt) and an upward force below standing height (N/m),
                                         # both damped, yaw and horizontal position free (envs/assist.py), at
                                         # full strength before `start`, fading linearly to 0 at `full`;
                                         # evaluation never; null = off (the object tasks)
estimator:                               # proprioceptive state estimator (paper), trained beside every policy
  hidden: [256, 256, 256, 128]           # ELU MLP on exactly the actor's input
  input_eps: 1.0e-2                      # input standardization (x - mean) / (std + eps), as the actor's
  target_eps: 1.0e-4                     # target standardization; the loss is MSE in standardized units
eval:
  enabled: true                          # evaluate the final policy into <run dir>/eval.json
  episodes: 4096
  seed: 1000                             # evaluation RNG seed (independent of training)
  max_envs: 4096                         # episodes are run in rounds of at most this many environments

hydra:
  run:
    dir: ${run_dir}
  sweep:
    dir: ${runs_root}
    subdir: ${task.name}/${variant.name}/seed${seed}
  output_subdir: null                    # the resolved config is written by blinddex (config.yaml)
  job:
    chdir: false
