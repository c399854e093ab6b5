"""Evaluations that run the closed loop: the recognition suite's episodes and their scores."""
