"""Figures drawn from the workflow's tables."""
