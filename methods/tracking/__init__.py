"""The tracker: follow a robot's frames through a map, searching near the last answer."""
