"""Theory the measurements are compared with; nothing here reads a solved sheet.

- :mod:`~comparisons.theory.dcone`           the exact small-slope d-cone (Cerda & Mahadevan), ε → 0
- :mod:`~comparisons.theory.force_equation`  the force equation and the R_c exponents it implies
"""
