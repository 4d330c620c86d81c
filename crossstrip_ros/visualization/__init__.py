"""Seeing the robot: its topics served to Foxglove, and the layout Foxglove shows them in."""
