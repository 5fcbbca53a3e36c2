"""Stereo ranging (thesis 4.4.6): triangulation, view matching, frame pairing. No ROS, no torch."""
