"""The bridge to the compiled core ``mobman_pin._core`` (:mod:`.bridge`: loading
it, the typed settings it takes) and a run of the closed loop on it
(:mod:`.loop`).
"""
