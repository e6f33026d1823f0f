"""Stages: compose physics and vision over in-memory objects (no argument parsing)."""
