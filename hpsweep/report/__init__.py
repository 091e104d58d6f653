"""Reporting: pooled statistics, the paper's tables, figures and Markdown reports."""
