"""The thesis re-run as one application of the library.

- `tables`: the thesis's 43 tables, cell for cell, and lookups into them.
- `study`: the tuning tables of Ch 2-3 re-run, with the thesis's claims on them judged.
- `compare`: the Ch 4-5 comparisons (MSE, TV, 2-norm per link) beside Tables 4.5.1-5.13.3.
- `reproduce`: every table and figure kind from one command (`jaxctrl reproduce`).
"""

from .tables import COMPARISON_TABLES, MEASURES, tables, thesis_values

__all__ = ["COMPARISON_TABLES", "MEASURES", "tables", "thesis_values"]
