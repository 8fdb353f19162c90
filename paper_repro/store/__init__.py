"""What a run records and where it is kept (layer 1, imports ``core``): ``result`` (``RunResult``),
``cache`` (the atomic, validated JSON result cache, ``ResultStore``, ``write_atomic``),
``provenance`` (code version, registry hash, machine, package versions).
"""
