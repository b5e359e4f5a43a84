"""What `servolink calibrate` accepts, declared once: calibrate.py checks against these and
cli.py builds its options from them. No cv2 here, so the CLI starts without OpenCV."""

DISTORTION_MODELS = ("none", "radial2", "plumb_bob", "rational")
TARGET_HINT = ("chessboard:COLSxROWS:SQUARE_M (inner corners), circles:COLSxROWS:SPACING_M"
               "[:asymmetric], or charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT (squares; DICT "
               "as DICT_5X5_100); for example chessboard:9x6:0.025")
