"""Short import path for :class:`~quadmpc.config.reader.Section` and
:class:`~quadmpc.config.reader.FieldError` (defined in :mod:`quadmpc.config.reader`)."""

from __future__ import annotations

from .config.reader import FieldError, Section

__all__ = ["FieldError", "Section"]
