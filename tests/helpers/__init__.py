"""Helpers shared by the tests: processes, DDS listeners, sample messages."""
