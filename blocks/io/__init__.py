"""Input and output: video and image files (cameras and serial devices to come)."""
