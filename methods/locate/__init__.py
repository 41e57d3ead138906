"""Locating a picture in a map beyond the thesis: the robust locate, yaw, calibrated decisions."""
