"""Problem description and shared mathematics: plant, gains and design model, units, exact
arithmetic, problem files, uncertainty boxes, input limits and budgets.
"""
