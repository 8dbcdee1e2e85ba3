"""The tiny dataset build fixtures (tiny, tiny_maps, make_tiny_config) live in tests/conftest.py,
shared with the env and evaluation tests."""
