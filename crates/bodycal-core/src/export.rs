//! Arrays for front ends (Python): per-frame joint positions, rotations, gaps.
