"""Reproduction of the results of thesis chapter 2 (figures 2.4 to 2.21 and Table 2.1).

``reproduce(out_dir)`` writes, for every result, a PNG (matplotlib, Agg backend) and a CSV of
the plotted data, and returns the list of produced items.  ``python -m mecanum.thesis --out
DIR`` and ``mecanum thesis --out DIR`` call it.  docs/seed-reproduction.md gives, for each
item, the procedure, the thesis's description and whether they agree.
"""

from .chapter2 import Item, reproduce

__all__ = ["Item", "reproduce"]
