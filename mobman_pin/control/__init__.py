"""The controller: the decoupling outputs (:mod:`.outputs`, eqs. 12-15), the
decoupling controller (:mod:`.controller`, eqs. 16-18), the disturbance
observer (:mod:`.observer`, eqs. 19-24), the references (:mod:`.references`),
the torque-limited QP (:mod:`.torque_qp`), what a controller is to a loop
(:mod:`.policy`) and the outer-loop laws (:mod:`.laws`).
"""
