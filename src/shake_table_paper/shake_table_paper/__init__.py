"""The values of Enokida, Ikago & Kajiwara (2022): :mod:`~shake_table_paper.values` (the parameters its
Sections 3-5 give) and :mod:`~shake_table_paper.results` (its Tables 1-3). Every default of the project that comes
from the paper is read from here."""
