"""Typer command modules. Each keeps heavy imports inside its function."""
