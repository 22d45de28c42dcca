"""Errors of the smart object format: one :class:`Problem` per mistake, located in its file.

A :class:`SmartObjectError` carries every :class:`Problem` found (the reader collects them
all rather than stopping at the first, so ``handhold validate`` can list them). A problem
found in a file prints as ``file:line:column: message``; one found in a Python object
before it was ever written (``SmartObject.add_*``, ``save``) prints as its message alone.
:class:`FieldError` is what the data model's value checks raise: it names the XML
attribute (or child element) at fault so that the reader can point at it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["FieldError", "Problem", "SmartObjectError"]


@dataclass(frozen=True)
class Problem:
    """One mistake in a smart object.

    Attributes
    ----------
    message : str
        What is wrong and what was expected.
    path : str or None
        The file (as given by the caller), or None for an object not read from a file.
    line : int
        1-based line; 0 when the problem concerns the whole file (its size, its encoding).
    column : int
        1-based column of the element's ``<`` or of the attribute's name; 0 when unknown.
    """

    message: str
    path: str | None = None
    line: int = 0
    column: int = 0

    def __str__(self) -> str:
        if self.path is None:
            return self.message
        if self.line <= 0:
            return f"{self.path}: {self.message}"
        return f"{self.path}:{self.line}:{self.column}: {self.message}"


class SmartObjectError(ValueError):
    """A smart object that cannot be read, written or built; the message lists every problem.

    Attributes
    ----------
    problems : tuple of Problem
        In file order (line, then column) when read from a file.
    """

    def __init__(self, problems: Sequence[Problem] | str) -> None:
        if isinstance(problems, str):
            problems = [Problem(problems)]
        self.problems: tuple[Problem, ...] = tuple(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


class FieldError(ValueError):
    """A value check of the data model failed.

    Parameters
    ----------
    attribute : str or None
        The XML attribute (or child element) at fault, e.g. ``"rotation"``; None for the
        element as a whole.
    message : str
        The full message, naming the item (``"handTarget 'LeftHand': ..."``).
    """

    def __init__(self, attribute: str | None, message: str) -> None:
        self.attribute = attribute
        super().__init__(message)
