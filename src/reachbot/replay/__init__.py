"""Replays of a run: the scene description, the live viewer, the offline HTML file, video."""
