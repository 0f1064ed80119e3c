"""One experiment as data: frozen, validated records (:mod:`.records`), TOML files
and ``--set`` overrides (:mod:`.files`), and running a scenario and writing
what it produced (:mod:`.experiment`).
"""
