"""Warp kernels and functions only: no I/O, no orchestration (that lives in the modules above)."""
