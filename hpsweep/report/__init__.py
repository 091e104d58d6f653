"""Reporting: pooled statistics, the paper's tables, figures and Markdown reports.

Every figure is drawn off-screen: the package selects matplotlib's Agg backend once, here, before any module of it
imports pyplot (a report needs no display).
"""

import matplotlib

matplotlib.use("Agg")
