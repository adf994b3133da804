"""Moved to tests/helpers/glove.py (shared test helpers live in tests/helpers/); kept as an alias."""

from .helpers.glove import RawClient, flat_board, start_glove_emulator  # noqa: F401
