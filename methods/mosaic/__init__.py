"""Mosaicing a survey into one map: sequential, global (pair graph), pair registration, compose."""
