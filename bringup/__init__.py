"""Bringup: run_all.py, per-node scripts, supervision, config."""
