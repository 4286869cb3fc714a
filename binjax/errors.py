"""binjax's exception families. Each message says what went wrong and what to do."""


class BinjaxError(Exception):
    """Base of every error a user can cause (bad file, bad option, unusable data)."""


class InputError(BinjaxError):
    """Unusable input files or options: missing, unreadable, unpaired, too few."""
