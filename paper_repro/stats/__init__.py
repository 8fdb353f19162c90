"""Statistics over stored runs (layer 4, imports ``store``, ``core``): ``paired`` (paired bootstrap
CIs, Wilcoxon, TOST, power), ``survival`` (Kaplan-Meier, log-rank, RMST), ``aggregate`` (IQM,
probability of improvement) and ``cost_model`` (modelled time = sum of count x unit cost).
"""
