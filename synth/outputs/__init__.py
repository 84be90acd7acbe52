"""Outputs: terminal reports, gain-table export, plots, simulation, files.
"""
