"""Evaluation against the paper's requirements, reports, comparisons, Monte Carlo."""
