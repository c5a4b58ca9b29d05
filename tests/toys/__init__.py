"""Three toy model parts, each one module plus its registration (the proofs of issue 17).

Importing a module registers its part; nothing else in bayesmap knows about them.
"""
