"""Statistics over stored runs (layer 4, imports ``store``, ``core``, and ``agent``/``env`` to time the
trainer's pieces): ``paired`` (paired bootstrap CIs, Wilcoxon, TOST, power), ``survival``
(Kaplan-Meier, log-rank, RMST), ``aggregate`` (IQM, probability of improvement), ``cost_model``
(modelled time = sum of count x unit cost) and ``cost_calibration`` (measuring those unit costs).
"""
