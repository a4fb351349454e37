"""Exception types of quadmpc."""

from __future__ import annotations

__all__ = ["ConfigError", "QuadmpcError"]


class QuadmpcError(Exception):
    """Base class of quadmpc's own errors."""


class ConfigError(QuadmpcError, ValueError):
    """An invalid configuration value; the message names the field and the expected form."""
