"""Errors a user sees as one clear line (the CLI prints them without a traceback)."""


class WarpdampError(Exception):
    """Base of the errors warpdamp raises for bad input or a failed run."""


class ConfigError(WarpdampError, ValueError):
    """A bad config value: names the key and the reason."""

    def __init__(self, key: str, reason: str):
        self.key = key
        self.reason = reason
        super().__init__(f"config key '{key}': {reason}")


def with_path(path, message) -> str:
    """``message`` named by its file once: as it is when it already holds ``path``, else after ``path: ``."""
    message = str(message)
    return message if str(path) in message else f"{path}: {message}"
