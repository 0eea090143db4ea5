"""Validation: scenario set, comparisons and report."""
