"""One module per task; `blinddex.envs.registry` imports every module here and registers its Task subclass."""
