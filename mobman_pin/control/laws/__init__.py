"""The outer-loop laws of the decoupling controller, one module each
(:mod:`.base`: the hook and the paper's PD, eq. 18; :mod:`.pid`,
:mod:`.sliding_mode`, :mod:`.tde`, :mod:`.adrc`) and the registry that names
them (:mod:`.registry`).
"""
