"""User-facing errors: entry points print their message as one line on stderr and exit with status 2."""


class BlindDexError(Exception):
    """A problem with the user's input (config, asset, checkpoint), reported without a traceback."""


class ConfigError(BlindDexError):
    """An invalid configuration: unknown task or variant, unsupported pair, bad value."""


class CheckpointError(BlindDexError):
    """A missing, corrupt or incompatible checkpoint."""
