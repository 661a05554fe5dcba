"""Analyses of a closed loop: poles, root loci and exact stability limits."""

# the digital implementations register themselves for the generic analyses (_dispatch.py)
from . import sampled  # noqa: E402, F401
