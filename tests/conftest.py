import os

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_unconfigure(config):
    # The Clothoids wheel (a benchmark anchor) has SWIG types that warn once more at interpreter
    # exit, after pytest's own filters are gone; keep that noise off the suite's last line.
    import warnings

    warnings.filterwarnings("ignore", message="builtin type", category=DeprecationWarning)
