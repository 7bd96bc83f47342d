"""Which extra of tether brings a module this install lacks: a command run on a simulator's
install (`pip install tether`, no torch) then says what to install instead of a traceback."""

from __future__ import annotations

import re
from importlib import metadata


def extra_for(module: str | None) -> str | None:
    """The extra of the installed tether whose requirements name the distribution of
    ``module``'s top-level package (torch -> learner), or None when none does."""
    if not module:
        return None
    top = module.partition(".")[0].lower()
    try:
        requirements = metadata.requires("tether") or []
    except metadata.PackageNotFoundError:
        return None
    for requirement in requirements:
        name, _, marker = requirement.partition(";")
        extra = re.search(r"extra\s*==\s*['\"]([^'\"]+)['\"]", marker)
        if extra and re.match(r"[\w.-]+", name.strip())[0].lower() == top:
            return extra[1]
    return None
