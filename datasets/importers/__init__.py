"""Importers of the field's public ground-texture datasets into groundmap sessions.

Each turns a dataset's own files into frames with poses in floor metres and
writes them as a session like a recorded one (:func:`.session_file.write_imported`):

- :mod:`.pose_lists` — HD Ground and Micro-GPS: an image path, then its 3×3
  image-to-map transform in map pixels;
- :mod:`.tum_images` — PathTex / GroundSLAM: an image list with times and a
  TUM trajectory.

``groundmap import`` (:mod:`.cli`) is the command.
"""
