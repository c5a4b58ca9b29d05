"""Stage 1, the sphere: real spherical harmonics, Wigner-d rotations, the kernels of each harmonic,
starry interop."""
