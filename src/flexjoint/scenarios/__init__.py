"""Scenario files shipped with flexjoint (the paper presets)."""
