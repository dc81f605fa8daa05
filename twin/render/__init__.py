"""Physically based frames with Mitsuba 3: marker appearances, sequences, sensor.

``geometry`` (marker meshes), ``mitsuba_scene`` (one marker's local scene), ``appearance``
(renders and photometry), ``frames`` (fast and full sequences, camera sway),
``sensor_model`` (noise and 8-bit read-out), ``staged`` (a scene's frame renderer). Mitsuba is
imported only when something is rendered (:func:`twin.backend.load_mitsuba`).
"""
