"""The studies of ``mobman reproduce``: the paper's section 5, the physical robot,
TIAGo, MuJoCo, the slip study, torque limits, the control laws; and the tuning
studies behind the shipped gains (:mod:`.observer_tuning`, :mod:`.law_tuning`).
"""
