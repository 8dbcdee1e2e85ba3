"""User-facing errors: the CLI prints their message on one line, without a traceback."""


class TopovlnError(Exception):
    """An error caused by the user's input (a recipe, a path, an option), not by a bug."""


class RecipeError(TopovlnError):
    """A recipe file or override is invalid; the message names the file, key and value."""


def require_at_least(config: object, minimum: int, *names: str) -> None:
    """A ``ValueError`` naming the first of ``config``'s fields ``names`` below ``minimum``."""
    for name in names:
        value = getattr(config, name)
        if value < minimum:
            raise ValueError(f"{type(config).__name__}.{name}={value!r}: must be >= {minimum}")
