"""The one exception of the client: what the service said, field by field."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional


@dataclass(frozen=True)
class FieldError:
    """One refused field of a spec: where, what it was, what is allowed."""

    path: str
    value: Any
    allowed: str


@dataclass
class GranflowError(Exception):
    """An answer of the service that is not a success, or no answer at all.

    ``code`` is the service's error code (``invalid``, ``not_found``, ``conflict``,
    ``unauthorized``, ...; ``unreachable`` when no answer came), ``status`` the HTTP
    status (0 without an answer), ``errors`` every refused field of a spec.
    """

    code: str
    message: str
    status: int = 0
    errors: List[FieldError] = field(default_factory=list)
    #: where a malformed body broke (``body``, ``query``, a JSON path)
    where: Optional[str] = None

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __reduce__(self):
        # pickled whole (multiprocessing hands errors between processes)
        return (type(self), (self.code, self.message, self.status, self.errors, self.where))

    def __str__(self) -> str:
        fields = "; ".join(f"{e.path} = {e.value!r}: {e.allowed}" for e in self.errors)
        return f"{self.code} ({self.status}): {self.message}" + (f" [{fields}]" if fields else "")

    @property
    def path(self) -> Optional[str]:
        """The first refused field's path (or where a malformed body broke)."""
        return self.errors[0].path if self.errors else self.where

    @property
    def allowed(self) -> Optional[str]:
        """The first refused field's allowed range."""
        return self.errors[0].allowed if self.errors else None

    @classmethod
    def from_answer(cls, status: int, body: Any, text: str) -> "GranflowError":
        if not isinstance(body, dict):
            return cls(code="http", message=text.strip() or f"HTTP {status}", status=status)
        errors = [FieldError(e.get("path", ""), e.get("value"), e.get("allowed", "")) for e in body.get("errors", [])]
        return cls(
            code=str(body.get("error", "http")),
            message=str(body.get("message", "")),
            status=status,
            errors=errors,
            where=body.get("path"),
        )
