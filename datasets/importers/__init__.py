"""Importers of the field's public ground-texture datasets into groundmap sessions.

Each turns a dataset's own files into frames with poses in floor metres and
writes them as a session like a recorded one (:func:`write_imported`):

- :func:`read_pose_list` — HD Ground and Micro-GPS: an image path, then its 3×3
  image-to-map transform in map pixels;
- :func:`read_timed_images` — PathTex / GroundSLAM: an image list with times and a
  TUM trajectory.

``groundmap import`` is the command.
"""

from ..._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "read_pose_list": "._pose_lists",
    "read_timed_images": "._tum_images",
    "write_imported": "._session_file",
})
