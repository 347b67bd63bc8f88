"""Metrics and analyses as pure functions over arrays and episodes: dataset quality, walking, push
recovery, replay comparison (DESIGN.md's analysis layer)."""
