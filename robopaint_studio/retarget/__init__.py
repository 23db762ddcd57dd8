"""Dex-Tactile retargeting: glove episode -> DexH13 robot hand (objective, solver, tactile synthesis, metrics,
presets)."""
