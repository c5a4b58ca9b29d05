"""Support shared by every stage: input checks, array types, seeds, BLAS threads."""
