"""Evaluation: the paper's format, parameter and plan success rates, measured on runs."""
