"""Stage 5, inference: emcee over the named parameters, resumable chain files, the run file."""
