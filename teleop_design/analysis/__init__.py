"""Analyses of a closed loop: poles, root loci and exact stability limits."""

# the digital implementations (the sampled package) are imported on the first digital
# analysis and register themselves then (_dispatch.py)
