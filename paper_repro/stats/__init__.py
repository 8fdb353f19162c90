"""Statistics over stored runs (imports ``core`` and ``store``, no training code): ``resampling``
(the one resampling engine), ``paired`` (paired comparisons, Wilcoxon, TOST, power), ``survival``
(Kaplan-Meier, log-rank, RMST), ``aggregate`` (IQM, probability of improvement) and ``cost_model``
(modelled time = sum of count x unit cost; the unit costs are measured by
``paper_repro.cost_calibration``, beside the bench).
"""
