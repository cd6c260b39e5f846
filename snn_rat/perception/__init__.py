"""Perception over raw sensor data: colours in camera frames (OpenCV), the LiDAR wall
reflex.  ``snn_rat.perception.lidar`` is numpy only; the colour modules load cv2."""
