"""Dual-arm coordinated carrying of a flexible object (seed 001)."""
