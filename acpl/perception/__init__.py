"""Perception: affordance frames estimated from camera images, tracked in the loop.

Sources share one interface (:class:`acpl.perception.tracking.Tracker`): detect,
then track every frame; the runtime reads the latest estimate of the task's
affordance frame and how old it is. ``truth`` reads the simulator; ``aruco``
detects ArUco stickers on the objects in the ``perception`` camera's images.
"""
