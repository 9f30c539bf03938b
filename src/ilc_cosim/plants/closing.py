"""The context-manager part every plant that holds resources shares."""

from __future__ import annotations

from typing import Self

__all__ = ["ClosesOnExit"]


class ClosesOnExit:
    """Mixin for an object with an idempotent ``close()``: ``with`` closes it, and so
    does garbage collection as a safety net (errors there are swallowed: the
    interpreter may be shutting down)."""

    def close(self) -> None:  # pragma: no cover - every user defines it
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - safety net
        try:
            self.close()
        except Exception:  # noqa: S110
            pass
