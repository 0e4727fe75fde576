"""Maintenance commands: the README's results section and whether results/ matches the code."""
