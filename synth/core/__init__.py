"""Problem description and shared mathematics: plant, gains and design model, requirements,
the environment, the sampled-data timing and velocity estimator, units, exact arithmetic,
problem files, uncertainty boxes, input limits, budgets, safe file writing and the version.
Imports nothing above it.
"""
