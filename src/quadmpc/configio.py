"""Former home of :class:`~quadmpc.config.reader.Section`; it now lives in
:mod:`quadmpc.config` (this name keeps existing imports working)."""

from __future__ import annotations

from .config.reader import FieldError, Section

__all__ = ["FieldError", "Section"]
