"""Seeing a run: its scene from the recorded arrays, an animation, live markers, Foxglove."""
