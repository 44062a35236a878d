"""Evaluation: methods x suite x seeds, the paper's tables and figures as commands."""
