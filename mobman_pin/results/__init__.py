"""What a run produced: labelled time series that save and load back
(:mod:`.result`), how a run fails (:mod:`.failures`), its metrics
(:mod:`.metrics`), figures (:mod:`.plots`) and Markdown tables
(:mod:`.tables`).
"""
