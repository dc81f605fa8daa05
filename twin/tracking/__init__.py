"""Tracking: ROIs, binarised-moment and weighted centroids, frame sources, px → mm."""
