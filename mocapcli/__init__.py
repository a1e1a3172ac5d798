"""mocapcli: command-line motion editing for BVH motion capture."""

__version__ = "0.1.0"
