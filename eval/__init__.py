"""The comparison suite and the benchmark command (``python -m eval compare|bench``)."""
