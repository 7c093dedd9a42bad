"""Compiled (numba) kernels for the hot loops: fused simulation + Gramian accumulation."""
