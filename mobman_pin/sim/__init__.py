"""The simulated closed loop on the rolling plant: the loop and its recorder
(:mod:`.rolling`), which engine runs it (:mod:`.engine`), and the world around
the controller: disturbances (:mod:`.disturbances`), sensors (:mod:`.sensing`),
actuators (:mod:`.actuation`), joint friction (:mod:`.friction`), the timing
rules (:mod:`.timing`); the compiled controller as a policy of any loop
(:mod:`.compiled_policy`) and the independent references the package is checked
against (:mod:`.verification`).
"""
