"""One error type for everything a user can get wrong in an input file.

An :class:`InputError` says *what* is wrong, *where* (file, row, column, field) and, when we
know it, *how to fix it*.  The CLI prints ``str(err)`` as one line and exits non-zero; the
service maps it to a 422 problem+json with the same fields.
"""

from __future__ import annotations

import re
from typing import TypedDict


class Location(TypedDict, total=False):
    """Where an :class:`InputError` points, as keyword arguments (``InputError(msg, **where)``)."""

    source: str
    row: int
    column: str
    field: str


class InputError(ValueError):
    """A problem with user input, located as precisely as we can.

    Parameters
    ----------
    message : what is wrong, in plain words.
    source : file name or other label of the input (e.g. ``"traj.csv"``).
    row : 1-based *line number* in the file, as editors show it (a CSV header is line 1, so
        the first data row is line 2); for JSON trajectories the 0-based point index is in
        ``field`` instead (``points[12]``).
    column : column name (CSV header name) or JSON key of the offending value.
    field : dotted path of the offending field in a structured document
        (``"platform.support_polygon[3]"``, ``"points[12].positions[2]"``).
    hint : how to fix it.
    """

    def __init__(
        self,
        message: str,
        *,
        source: str | None = None,
        row: int | None = None,
        column: str | None = None,
        field: str | None = None,
        hint: str | None = None,
    ) -> None:
        self.message = message
        self.source = source
        self.row = row
        self.column = column
        self.field = field
        self.hint = hint
        super().__init__(self.__str__())

    def __reduce__(self) -> tuple[object, ...]:
        """Pickled with its fields (it crosses from the service's upload processes)."""
        return (_rebuild, (self.message, self.to_dict()))

    def location(self) -> str:
        """``source, line N, column 'c', field f``: the parts that are set, less a column or
        field the message already names (``unknown column 'q33'`` needs no ``column 'q33'``
        before it)."""
        parts = []
        if self.source:
            parts.append(self.source)
        if self.row is not None:
            parts.append(f"line {self.row}")
        if self.column is not None and repr(self.column) not in self.message:
            parts.append(f"column {self.column!r}")
        if self.field is not None and not _names(self.message, self.field):
            parts.append(f"field {self.field}")
        return ", ".join(parts)

    def __str__(self) -> str:
        loc = self.location()
        text = f"{loc}: {self.message}" if loc else self.message
        if self.hint:
            text += f" ({self.hint})"
        return text

    def to_dict(self) -> dict[str, object]:
        """Machine-readable form (for problem+json and JSON CLI output)."""
        return {
            k: v
            for k, v in {
                "message": self.message,
                "source": self.source,
                "row": self.row,
                "column": self.column,
                "field": self.field,
                "hint": self.hint,
            }.items()
            if v is not None
        }


def _names(message: str, field: str) -> bool:
    """Whether ``message`` names ``field`` as a whole (``std`` in "std must be an object", not
    ``t`` in "the time")."""
    return re.search(rf"(?<![\w.\[]){re.escape(field)}(?![\w.\[])", message) is not None


def _rebuild(message: str, fields: dict[str, object]) -> InputError:
    fields = {k: v for k, v in fields.items() if k != "message"}
    return InputError(message, **fields)  # type: ignore[arg-type]
