"""Analyses on models and metamodels: screening, sensitivity indices, inverse problems, UQ."""
