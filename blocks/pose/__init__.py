"""Poses: 4 x 4 homogeneous transforms aTb (p_a = aTb p_b, ViSP's cMo), their product,
rigid inverse, and the 6-vector [t, theta-u] or [t, roll-pitch-yaw] forms
(docs/vision-conventions.md, Poses)."""
