"""Shared pytest fixtures. Outputs go under tmp_path; nothing is written into the repo."""

import os

import matplotlib

matplotlib.use("Agg")  # no screen on CI
os.environ.setdefault("MPLBACKEND", "Agg")
