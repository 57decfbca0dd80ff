"""Errors that the CLI turns into one clear line and a non-zero exit code."""


class DillError(Exception):
    """A problem the user can fix (bad input, missing file, ...). Exit code 1."""

    exit_code = 1


class ConfigError(DillError):
    """An unknown parameter or a bad value in params.yaml or --set. Exit code 2."""

    exit_code = 2


class DataError(DillError):
    """A missing, truncated, foreign or inconsistent data file."""
