"""Analysis: every check of a gain set (the verifier, robust, digital and contact analysis),
with the checks' keys and verdict plumbing in :mod:`synth.analysis.checks`. Never imports
synthesis or outputs.
"""
