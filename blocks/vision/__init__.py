"""Image processing: colour conversion, thresholds, morphology, blob analysis, drawing."""
