"""Exceptions raised for invalid input.

Every check of user-supplied data (maps, priors, betas, files) raises
:class:`InputError` with a one-line message that names what is wrong and where. The
command-line interface turns it into that line on standard error and exit status 2.
"""

__all__ = ["InputError"]


class InputError(ValueError):
    """Invalid input: a bad array, prior, parameter or file.

    A subclass of :class:`ValueError`, so code that already catches ``ValueError`` keeps
    working. The message is a single line.
    """
