"""The one error of a refused parameter, file or value: one line that names it."""
from __future__ import annotations

from typing import Any

# the longest message a ParameterError keeps (a 5 MB value would otherwise be its message)
MAX_MESSAGE_CHARS = 600


def shown(value: Any, limit: int = 80) -> str:
    """repr(value) for a message, cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else f'{text[:limit]}... ({len(text)} characters)'


class ParameterError(ValueError):
    """A parameter value is not allowed; the message names the parameter and the rule (cut
    to MAX_MESSAGE_CHARS: one line, whatever the value)."""

    def __init__(self, message: str) -> None:
        message = ' '.join(str(message).split('\n'))
        if len(message) > MAX_MESSAGE_CHARS:
            message = message[:MAX_MESSAGE_CHARS] + f'... ({len(message)} characters)'
        super().__init__(message)
