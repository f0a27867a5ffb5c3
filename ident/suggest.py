"""The likely word of a misspelt one, for error messages: ``did you mean 'wls'?`` (difflib).

Every front end names the closest of the words it takes when a word is not one of them: the
CLI's choices (a usage error, exit 2), the robots (``--robot pandaa`` names ``panda``).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


def did_you_mean(value: object, words: Iterable[str]) -> str:
    """``did you mean 'wls'?`` for the closest of ``words``, or an empty string.

    >>> did_you_mean("wlss", ["ols", "wls"])
    "did you mean 'wls'?"
    >>> did_you_mean("xyz", ["ols", "wls"])
    ''
    """
    words = list(words)
    text = str(value)
    close = difflib.get_close_matches(text, words, n=1, cutoff=0.6)
    if not close:
        lower = {w.lower(): w for w in words}
        close = [lower[w] for w in difflib.get_close_matches(text.lower(), list(lower), n=1)]
    return f"did you mean {close[0]!r}?" if close else ""


def unknown_word(what: str, value: object, words: Iterable[str]) -> str:
    """The message of a word not among ``words``: the words, then the likely one.

    >>> unknown_word("--method", "wlss", ["ols", "wls"])
    "--method must be one of ols, wls; got 'wlss'; did you mean 'wls'?"
    """
    words = tuple(words)
    hint = did_you_mean(value, words)
    message = f"{what} must be one of {', '.join(words)}; got {value!r}"
    return f"{message}; {hint}" if hint else message
