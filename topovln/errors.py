"""User-facing errors: the CLI prints their message on one line, without a traceback."""


class TopovlnError(Exception):
    """An error caused by the user's input (a recipe, a path, an option), not by a bug."""


class RecipeError(TopovlnError):
    """A recipe file or override is invalid; the message names the file, key and value."""
