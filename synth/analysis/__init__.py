"""Analysis: every check of a gain set (the verifier, robust, digital and contact analysis).
Never imports synthesis.
"""
