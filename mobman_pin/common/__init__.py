"""Small utilities every part of the package shares: checks at the boundaries
(:mod:`.validation`), memory budgets (:mod:`.budget`), SIGINT and SIGTERM
(:mod:`.interrupts`), where the package's files are (:mod:`.locations`) and
where a file may point (:mod:`.confinement`), the records' documented
attributes (:mod:`.docstrings`).

Imports nothing of the package but :mod:`mobman_pin.exceptions`.
"""
