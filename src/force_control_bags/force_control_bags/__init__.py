"""Bags: the MCAP writer and reader, vectorised decoding, and the analysis of recorded runs (no ROS)."""
