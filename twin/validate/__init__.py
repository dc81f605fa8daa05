"""Scores of every stage against the ground truth the twin knows."""
