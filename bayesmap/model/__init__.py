"""Stage 4, the model: parameters, map priors, linear components, channels and the exact
evidence."""
