"""Analyses of a closed loop: poles, root loci and exact stability limits."""
