//! Camera models (Kalibr names): `pinhole-radtan`, `pinhole-equi`, `pinhole-none`.
//!
//! Pixels follow OpenCV: the centre of the top-left pixel is (0, 0). Intrinsic parameters are
//! stored as one flat vector `[fx, fy, cx, cy, distortion…]` so the solver can treat them as a
//! Euclidean variable and fix any subset of them.
