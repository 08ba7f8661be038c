"""The one exception type backends raise for problems a user can fix."""

from __future__ import annotations


class BackendError(Exception):
    """A backend cannot emit what was asked (unknown name, broken template, ...).

    The message names the file and line where one is known, and says what to do.
    """
