"""Running a compiled Model: the schedulers, real-time pacing, recording and logs."""
