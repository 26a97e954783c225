"""The library's own exception types: bad input that the library refuses, by domain.

Every error the library raises for bad input (a parameter, a coefficient table, a recording, a
scenario, run options) derives from :class:`ParachuteSimError`. The command line turns exactly these
(and its usage errors) into one line on stderr and exit status 2; any other exception is a bug and
ends with a traceback and exit status 1. Each is also a ``ValueError`` (or, for storage faults, an
``OSError``) so that callers who catch those keep working.

This module is at the bottom of the layers (it imports nothing of the package), so every layer can
define its errors on it.
"""


class ParachuteSimError(Exception):
    """Base of every error that means "this input is refused" (never a bug)."""


class InputError(ParachuteSimError, ValueError):
    """Bad run options (duration, output step, integration step, method, ...): the message names
    the option and what is allowed."""
