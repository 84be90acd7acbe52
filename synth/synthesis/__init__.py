"""Synthesis: the CasADi/IPOPT formulation, the optimiser, sweeps and schedules. Judged by
analysis, never the other way round.
"""
